#version 330
// Far trees and buildings as point sprites: one vertex each. The sprite is sized to the
// object's projected height and width; where that is under u_thin pixels, only a share of the
// instances (by their random rank) is drawn, each as large as u_thin: the cover they would have
// had times u_density (< 1 where the ground below is painted like them, as forest canopy is).
//
// A sprite's fragments run many times per vertex (a CPU rasteriser shades whole 4 x 4 blocks),
// so all that is the same over a sprite is worked out here, once: its colours with the haze
// already applied, its light, and (schematic style) its outline-pass codes. Every output is flat.
// Compiled per style (REALISTIC or SCHEMATIC) and shape, like the fragment shaders.
#include common.glsl
#ifdef REALISTIC
#include realistic_palette.glsl
#endif

in vec4 i_pos_h;
in vec4 i_shape;
in vec4 i_look;

uniform float u_thin;    // pixels
uniform float u_density; // cover kept of thinned sprites

flat out vec4 v_axis;    // xy: object's up direction on screen (point-coordinate units, y up);
                         // z: kind; w: 1 in the sun, 0 in a cast shadow (realistic)
flat out vec4 v_size;    // half length, half width (sprite units), view elevation sine;
                         // w (schematic): > 0 where the sunny side has positive coordinate b
flat out vec4 v_body;    // crown or roof colour, times (1 - haze); w (schematic): its shade
flat out vec4 v_stem;    // trunk or wall colour, times (1 - haze); w (schematic): its shade
flat out vec3 v_haze;    // haze colour times haze
#ifndef REALISTIC
#include schematic_palette.glsl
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
    v_axis = vec4(along > 1e-3 ? axis / length(axis) : vec2(0.0, 1.0), kind, 1.0);
    v_size = vec4(along / size, across / size, clamp(-dir.z, 0.0, 1.0), 0.0);
    gl_PointSize = min(size, 255.0);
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
    v_body = vec4(body * (1.0 - haze), 1.0);
    v_stem = vec4(stem * (1.0 - haze), 1.0);
    v_haze = haze_colour(dir) * haze;
    v_axis.w = sunlit_at(centre.xy);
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
    v_haze = mix(PAPER, u_background.rgb, u_forward.w) * k;
    v_size.w = dot(u_right.xyz, u_sun.xyz);
    // symbols too small to carry an outline are marked (id + 64): the outline pass skips them
    float small = gl_PointSize < SMALL_PX ? 64.0 : 0.0;
    v_aux = aux_codes(33.0 + kind * 2.0 + small, -u_forward.xyz, cc.w);
#endif
    gl_Position = cc;
}
