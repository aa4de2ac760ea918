#version 330
#include common.glsl

noperspective in vec4 v_far;
out vec4 f_colour;

void main() {
    vec3 dir = normalize(v_far.xyz / v_far.w - u_eye.xyz);
    f_colour = vec4(sky_colour(dir), 1.0);
}
