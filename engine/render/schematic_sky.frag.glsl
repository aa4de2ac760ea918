#version 330
// Paper above the horizon, a little cooler towards the zenith.
#include common.glsl
#include schematic_common.glsl

in vec2 v_ndc;

void main() {
    vec4 far = u_inv_vp * vec4(v_ndc, 1.0, 1.0);
    vec3 dir = normalize(far.xyz / far.w - u_eye.xyz);
    vec3 sky = mix(PAPER, vec3(0.85, 0.90, 0.95), clamp(dir.z * 1.5, 0.0, 1.0));
    f_colour = vec4(mix(sky, u_background.rgb, u_forward.w), 1.0);
    f_aux = vec4(0.0, 0.0, 1.0, 1.0);
}
