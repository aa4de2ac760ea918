#version 330
#include common.glsl
#include realistic_palette.glsl

in vec3 v_world;
in vec3 v_normal;
in vec3 v_local;
flat in vec4 v_look;
flat in float v_kind;
in float v_part;
in float v_up;
in vec4 v_haze;
in float v_sunlit;
out vec4 f_colour;

void main() {
    vec3 n = normalize(v_normal);
    vec3 col;
    float occlusion = 1.0;
    if (v_kind < 4.0) {
        if (v_part > 0.5) {
            col = crown_colour(v_kind, v_look.x);
            occlusion = 0.45 + 0.55 * clamp(v_up, 0.0, 1.0);
            // leaves scatter light: soften the terminator
            n = normalize(n + vec3(0.0, 0.0, 0.35));
        } else col = TRUNK;
    } else if (v_part > 0.5 || n.z > 0.7) {
        col = roof_colour(v_kind, v_look.x);
    } else {
        col = wall_colour(v_kind, v_look.x);
        // windows: one per 3 m of wall and storey, fading out where they would shimmer
        float fp = length(fwidth(v_local));
        vec2 t = vec2(abs(n.x) > abs(n.y) ? v_local.y : v_local.x, v_local.z);
        float win = stripes(t.x / 3.0 + 0.3, 0.4, fp / 3.0) * stripes(t.y / 3.0 + 0.15, 0.45, fp / 3.0);
        win *= step(1.0, v_local.z);
        col = mix(col, vec3(0.20, 0.22, 0.26), win * 0.8);
    }
    if (u_right.w > 0.5 && v_look.y > 0.5) col = u_changed.rgb;
    col *= light(n, occlusion, v_sunlit);
    f_colour = vec4(mix(col, v_haze.rgb, v_haze.a), 1.0);
}
