#version 330
// Far trees and buildings as symbols: a triangle for a conifer, a disc on a stem for a broadleaf,
// a block with a roof for a building; light and shade as two flat halves.
#include common.glsl
#include schematic_common.glsl

in vec2 v_axis;
in vec3 v_size;
flat in vec4 v_look;
flat in float v_kind;
in vec4 v_haze;
in float v_pixels;

void main() {
    vec2 q = vec2(gl_PointCoord.x * 2.0 - 1.0, 1.0 - gl_PointCoord.y * 2.0);
    float a = dot(q, v_axis), b = dot(q, vec2(v_axis.y, -v_axis.x));
    float hl = max(v_size.x, 1e-3), hw = max(v_size.y, 1e-3), se = v_size.z;
    float t = (a + hl) / (2.0 * hl);
    float lit = dot(u_right.xyz, u_sun.xyz) * b > 0.0 ? 1.0 : 0.82;   // the sunny half
    vec3 col;
    float part = 1.0;
#if defined(SHAPE_CONE)
    float half_w = hw * clamp((1.0 - t) / 0.85, 0.0, 1.0);
    bool crown = (t > 0.15 && abs(b) < half_w) || (b * b / (hw * hw) + pow((a + 0.7 * hl) / max(hw * se, 1e-3), 2.0) < 1.0);
    bool stem = t > 0.0 && t <= 0.15 && abs(b) < 0.12 * hw + 0.03;
    if (!crown && !stem) discard;
    col = crown ? vec3(0.24, 0.48, 0.30) * lit : vec3(0.50, 0.38, 0.28);
    part = crown ? 1.0 : 0.0;
#elif defined(SHAPE_BALL)
    bool bush = v_kind == 2.0;
    float ca = bush ? 0.0 : 0.24 * hl;
    float sa = sqrt(pow(bush ? hl : 0.76 * hl, 2.0) + pow(hw * se, 2.0));
    float r2 = (b / hw) * (b / hw) + pow((a - ca) / max(sa, 1e-3), 2.0);
    bool stem = !bush && t > 0.0 && t < 0.5 && abs(b) < 0.12 * hw + 0.03;
    if (r2 > 1.0 && !stem) discard;
    col = r2 <= 1.0 ? vec3(0.44, 0.66, 0.32) * lit : vec3(0.50, 0.38, 0.28);
    part = r2 <= 1.0 ? 1.0 : 0.0;
#else
    float top = hl + hw * se;
    if (abs(b) > hw || a < -hl || a > top) discard;
    bool roof = (a + hl) / (top + hl) > (v_kind == 4.0 ? 0.55 : 0.85) * (1.0 - se);
    col = roof ? (v_kind == 6.0 ? vec3(0.90, 0.84, 0.70) : vec3(0.74, 0.38, 0.30)) : vec3(0.95, 0.92, 0.85) * lit;
    part = roof ? 1.0 : 0.0;
#endif
    col *= 0.94 + 0.12 * v_look.x;
    bool mark = u_right.w > 0.5 && v_look.y > 0.5;
    col = mark ? u_changed.rgb : col;
    f_colour = vec4(fade(col, v_haze.a), 1.0);
    // symbols too small to carry an outline are marked (id + 64): the outline pass skips them
    float small = v_pixels < SMALL_PX ? 64.0 : 0.0;
    f_aux = pack_aux(32.0 + v_kind * 2.0 + part + small, -u_forward.xyz);
}
