#version 330
// Country beyond the modelled landscape: a muted patchwork, deliberately without detail, so
// that it reads as surroundings and not as part of the result.
#include common.glsl

in vec3 v_world;
in vec4 v_haze;
flat in vec3 v_light;
out vec4 f_colour;

void main() {
    vec2 p = v_world.xy;
    float fp = length(fwidth(p));
    float n = mix(vnoise(p / 700.0), 0.5, clamp(fp / 700.0, 0.0, 1.0));
    vec3 col = mix(vec3(0.33, 0.42, 0.22), vec3(0.45, 0.47, 0.31), n) * 0.8;
    col *= v_light;
    f_colour = vec4(mix(col, v_haze.rgb, v_haze.a), 1.0);
}
