#version 330
#include common.glsl

in vec2 v_ndc;
out vec4 f_colour;

void main() {
    vec4 far = u_inv_vp * vec4(v_ndc, 1.0, 1.0);
    vec3 dir = normalize(far.xyz / far.w - u_eye.xyz);
    f_colour = vec4(sky_colour(dir), 1.0);
}
