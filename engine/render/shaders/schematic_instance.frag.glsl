#version 330
// Near trees and buildings as simple flat-banded solids; each part its own id for outlines.
#include common.glsl
#include schematic_common.glsl

in vec3 v_world;
in vec3 v_normal;
in vec3 v_local;
flat in vec4 v_look;
flat in float v_kind;
in float v_part;
in float v_up;
in vec4 v_haze;
in float v_pixels;

vec3 symbol_colour(float kind, float part) {
    if (kind == 0.0) return part > 0.5 ? vec3(0.24, 0.48, 0.30) : vec3(0.50, 0.38, 0.28);
    if (kind < 4.0) return part > 0.5 ? vec3(0.44, 0.66, 0.32) : vec3(0.50, 0.38, 0.28);
    if (kind == 6.0) return part > 0.5 ? vec3(0.90, 0.84, 0.70) : vec3(0.96, 0.93, 0.86);   // flat stone roofs
    return part > 0.5 ? vec3(0.74, 0.38, 0.30) : vec3(0.95, 0.92, 0.85);
}

void main() {
    vec3 n = normalize(v_normal);
    vec3 col = symbol_colour(v_kind, v_part) * (0.94 + 0.12 * v_look.x);
    bool mark = u_right.w > 0.5 && v_look.y > 0.5;
    col = mark ? u_changed.rgb : col;
    col *= banded(n);
    f_colour = vec4(fade(col, v_haze.a), 1.0);
    // objects too small on screen to carry an outline are marked (id + 64): no ink
    f_aux = pack_aux(32.0 + v_kind * 2.0 + v_part + (v_pixels < SMALL_PX ? 64.0 : 0.0), n);
}
