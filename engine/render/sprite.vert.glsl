#version 330
// Far trees and buildings as point sprites: one vertex each. The sprite is sized to the
// object's projected height and width; where that is under u_thin pixels, only a share of the
// instances (by their random rank) is drawn, each as large as u_thin: the cover they would have
// had times u_density (< 1 where the ground below is painted like them, as forest canopy is).
#include common.glsl

in vec4 i_pos_h;
in vec4 i_shape;
in vec4 i_look;

uniform float u_thin;    // pixels
uniform float u_density; // cover kept of thinned sprites

out vec2 v_axis;         // object's up direction on screen (point-coordinate units, y up)
out vec3 v_size;         // half length, half width (sprite units), view elevation sine
flat out vec4 v_look;
flat out float v_kind;
out vec4 v_haze;
out float v_sunlit;      // 0 in a cast shadow
out float v_pixels;     // sprite size

void main() {
    float kind = i_shape.w;
    float top = i_pos_h.w + (kind == 4.0 ? i_shape.x * 0.75 : 0.0);
    vec3 base = i_pos_h.xyz;
    vec3 centre = base + vec3(0.0, 0.0, 0.5 * top);
    vec4 cb = u_vp * vec4(base, 1.0), ct = u_vp * vec4(base + vec3(0.0, 0.0, top), 1.0);
    vec4 cc = u_vp * vec4(centre, 1.0);
    v_look = i_look; v_kind = kind;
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
    v_sunlit = sunlit_at(centre.xy);
    v_haze = vec4(haze_colour(dir), haze_amount(length(centre - u_eye.xyz), centre.z - u_eye.z));
    v_axis = along > 1e-3 ? axis / length(axis) : vec2(0.0, 1.0);
    v_size = vec3(along / size, across / size, clamp(-dir.z, 0.0, 1.0));
    gl_PointSize = min(size, 255.0);
    v_pixels = gl_PointSize;
    gl_Position = cc;
}
