#version 330
// Far trees and buildings as point sprites: one vertex each. The sprite is sized to the
// object's projected height and width; where that is under u_thin pixels, only a share of the
// instances (by their random rank) is drawn, each as large as u_thin: the cover they would have
// had times u_density (< 1 where the ground below is painted like them, as forest canopy is).
//
// A sprite's fragments run many times per vertex (a CPU rasteriser shades whole 4 x 4 blocks),
// so all that is the same over a sprite is worked out here, once: its colours with the haze
// already applied (and the light, where it is the same all over a part), its shape as linear
// functions of gl_PointCoord (the fragment shader evaluates each with two multiply-adds), and,
// in the schematic style, fade and outline codes. Every output is flat. Compiled per style
// (REALISTIC or SCHEMATIC) and shape (SHAPE_CONE, SHAPE_BALL, SHAPE_BUILDING).
//
// Sprite coordinates: a along the object's axis, b across it, both -1..1 over the sprite;
// the object spans a in -hl..hl (hl, hw: its half length and width in those units).
#include common.glsl
#ifdef REALISTIC
#include realistic_palette.glsl
#else
#include schematic_palette.glsl
#endif

in vec4 i_pos_h;
in vec4 i_shape;
in vec4 i_look;

uniform float u_thin;    // pixels
uniform float u_density; // cover kept of thinned sprites

flat out vec4 v_t;       // xyz: the shape's coordinate along the axis (see each shape) as
                         // dot(xyz, (gl_PointCoord, 1)); w: a shape constant
flat out vec4 v_b;       // xyz: b / hw likewise; w: a shape constant
flat out vec4 v_body;    // crown or roof colour, times (1 - haze); w: see below
flat out vec4 v_stem;    // trunk or wall colour, times (1 - haze); w: see below
flat out vec4 v_haze;    // haze colour times haze; w (schematic): > 0 where the sunny side has b > 0
#ifndef REALISTIC
flat out vec4 v_aux;     // outline-pass codes of the body (the stem's id is one less)
#endif

void main() {
    float kind = i_shape.w;
    float top = i_pos_h.w + (kind == 4.0 ? i_shape.x * 0.75 : 0.0);
    vec3 base = i_pos_h.xyz;
    vec3 centre = base + vec3(0.0, 0.0, 0.5 * top);
    vec4 cb = u_vp * vec4(base, 1.0), ct = u_vp * vec4(base + vec3(0.0, 0.0, top), 1.0);
    vec4 cc = u_vp * vec4(centre, 1.0);
    if (cc.w <= u_up.w || cb.w <= 0.0 || ct.w <= 0.0) { gl_Position = vec4(2.0, 2.0, 2.0, 1.0); return; }
    vec2 axis = (ct.xy / ct.w - cb.xy / cb.w) * 0.5 * u_screen.xy;    // pixels
    float along = length(axis);
    float across = 2.0 * max(i_shape.x, kind >= 4.0 ? i_shape.y : 0.0) * u_eye.w / cc.w;
    float size = max(along, across) * 1.08 + 1.0;
    if (size < u_thin) {
        float keep = max(size * size / (u_thin * u_thin), 0.1);
        if (i_look.z > keep * mix(u_density, 1.0, keep)) { gl_Position = vec4(2.0, 2.0, 2.0, 1.0); return; }
        float grow = inversesqrt(keep);
        along *= grow; across *= grow; size = max(along, across) * 1.08 + 1.0;
    }
    vec3 dir = normalize(centre - u_eye.xyz);
    float haze = haze_amount(length(centre - u_eye.xyz), centre.z - u_eye.z);
    gl_PointSize = min(size, 255.0);

    // the object's up direction on screen (point-coordinate units, y up) and its extent
    vec2 ax = along > 1e-3 ? axis / length(axis) : vec2(0.0, 1.0);
    float hl = max(along / size, 1e-3), hw = max(across / size, 1e-3), se = clamp(-dir.z, 0.0, 1.0);
    // with q = (2 x - 1, 1 - 2 y) for gl_PointCoord (x, y): a = dot(q, ax), b = dot(q, (ax.y, -ax.x))
    vec3 a_of = vec3(2.0 * ax.x, -2.0 * ax.y, ax.y - ax.x);
    vec3 b_of = vec3(2.0 * ax.y, 2.0 * ax.x, -ax.y - ax.x);
    v_b = vec4(b_of / hw, 0.0);

#if defined(SHAPE_CONE)
    // t = (a + hl) / (2 hl): 0 at the foot, 1 at the top; w: the ellipse of the crown's base
    // (centred at t = CONE_BASE) as b'^2 + w * (t - CONE_BASE)^2 < 1
#ifdef REALISTIC
    const float CONE_BASE = 0.12, STEM_W = 0.1, STEM_PX = 0.02;
#else
    const float CONE_BASE = 0.15, STEM_W = 0.12, STEM_PX = 0.03;
#endif
    v_t = vec4(a_of / (2.0 * hl) + vec3(0.0, 0.0, 0.5), pow(2.0 * hl / max(hw * se, 1e-3), 2.0));
    v_b.w = (STEM_W * hw + STEM_PX) / hw;                   // the stem's half width
#elif defined(SHAPE_BALL)
    // na: along the axis from the crown's centre, in units of its half height (bushes sit on
    // the ground); t in 0..0.5 (the stem) is na in v_t.w .. v_stem.w
    bool bush = kind == 2.0;
    float ca = bush ? 0.0 : 0.24 * hl;
    float sa = max(sqrt(pow(bush ? hl : 0.76 * hl, 2.0) + pow(hw * se, 2.0)), 1e-3);
#ifdef REALISTIC
    const float STEM_PX = 0.02;
#else
    const float STEM_PX = 0.03;
#endif
    v_t = vec4((a_of - vec3(0.0, 0.0, ca)) / sa, (-hl - ca) / sa);
    v_b.w = bush ? -1.0 : (0.12 * hw + STEM_PX) / hw;
    float stem_top = -ca / sa;
#else
    // u = (a + hl) / (top + hl): 0 at the foot, 1 at the roof top; roof above v_t.w
    float roof_top = hl + hw * se;
    float roof_from = (kind == 4.0 ? 0.55 : 0.85) * (1.0 - se);
    v_t = vec4((a_of + vec3(0.0, 0.0, hl)) / (roof_top + hl), roof_from);
#endif

    bool mark = u_right.w > 0.5 && i_look.y > 0.5;
#ifdef REALISTIC
    vec3 body, stem;
#if defined(SHAPE_BUILDING)
    body = roof_colour(kind, i_look.x);
    stem = wall_colour(kind, i_look.x);
#else
    body = crown_colour(kind, i_look.x);
    stem = TRUNK;
#endif
    if (mark) { body = u_changed.rgb; stem = u_changed.rgb; }
    float sunlit = sunlit_at(centre.xy);
    body *= 1.0 - haze;
    stem *= 1.0 - haze;
#if defined(SHAPE_BUILDING)       // flat roof and walls facing the viewer: light the same all over
    body *= light(vec3(0.0, 0.0, 1.0), 1.0, sunlit);
    stem *= light(normalize(vec3(-u_forward.xy, 0.0)), 1.0, sunlit);
#elif defined(SHAPE_BALL)         // the stem faces the viewer
    stem *= light(-u_forward.xyz, 1.0, sunlit);
#endif
    v_body = vec4(body, sunlit);
    v_stem = vec4(stem, 0.0);
    v_haze = vec4(haze_colour(dir) * haze, 0.0);
#else
    vec3 body, stem;
    vec2 shade;                                          // the sunny half is lit, the other not
#if defined(SHAPE_CONE)
    body = vec3(0.24, 0.48, 0.30); stem = vec3(0.50, 0.38, 0.28); shade = vec2(0.82, 1.0);
#elif defined(SHAPE_BALL)
    body = vec3(0.44, 0.66, 0.32); stem = vec3(0.50, 0.38, 0.28); shade = vec2(0.82, 1.0);
#else
    body = kind == 6.0 ? vec3(0.90, 0.84, 0.70) : vec3(0.74, 0.38, 0.30); stem = vec3(0.95, 0.92, 0.85);
    shade = vec2(1.0, 0.82);
#endif
    float tint = 0.94 + 0.12 * i_look.x;
    body *= tint; stem *= tint;
    if (mark) { body = u_changed.rgb; stem = u_changed.rgb; shade = vec2(1.0); }
    float k = 0.4 * haze;                                // fade(): the paper shows through
    v_body = vec4(body * (1.0 - k), shade.x);
    v_stem = vec4(stem * (1.0 - k), shade.y);
    v_haze = vec4(mix(PAPER, u_background.rgb, u_forward.w) * k, dot(u_right.xyz, u_sun.xyz));
    // symbols too small to carry an outline are marked (id + 64): the outline pass skips them
    float small = gl_PointSize < SMALL_PX ? 64.0 : 0.0;
    v_aux = aux_codes(33.0 + kind * 2.0 + small, -u_forward.xyz, cc.w);
#endif
#if defined(SHAPE_BALL)
    v_stem.w = stem_top;                                 // (the stem is never shaded)
#endif
    gl_Position = cc;
}
