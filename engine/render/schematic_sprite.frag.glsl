#version 330
// Far trees and buildings as symbols: a triangle for a conifer, a disc on a stem for a broadleaf,
// a block with a roof for a building; light and shade as two flat halves. Colours, fade and
// outline codes come worked out per sprite (sprite.vert.glsl): here only the shape.
#include common.glsl
#include schematic_common.glsl

flat in vec4 v_axis;
flat in vec4 v_size;
flat in vec4 v_body;
flat in vec4 v_stem;
flat in vec3 v_haze;
flat in vec4 v_aux;

void main() {
    vec2 q = vec2(gl_PointCoord.x * 2.0 - 1.0, 1.0 - gl_PointCoord.y * 2.0);
    float a = dot(q, v_axis.xy), b = dot(q, vec2(v_axis.y, -v_axis.x));
    float hl = max(v_size.x, 1e-3), hw = max(v_size.y, 1e-3), se = v_size.z;
    float t = (a + hl) / (2.0 * hl);
    bool sunny = v_size.w * b > 0.0;
    bool body;
#if defined(SHAPE_CONE)
    float half_w = hw * clamp((1.0 - t) / 0.85, 0.0, 1.0);
    body = (t > 0.15 && abs(b) < half_w) || (b * b / (hw * hw) + pow((a + 0.7 * hl) / max(hw * se, 1e-3), 2.0) < 1.0);
    bool stem = t > 0.0 && t <= 0.15 && abs(b) < 0.12 * hw + 0.03;
    if (!body && !stem) discard;
#elif defined(SHAPE_BALL)
    bool bush = v_axis.z == 2.0;
    float ca = bush ? 0.0 : 0.24 * hl;
    float sa = sqrt(pow(bush ? hl : 0.76 * hl, 2.0) + pow(hw * se, 2.0));
    float r2 = (b / hw) * (b / hw) + pow((a - ca) / max(sa, 1e-3), 2.0);
    bool stem = !bush && t > 0.0 && t < 0.5 && abs(b) < 0.12 * hw + 0.03;
    if (r2 > 1.0 && !stem) discard;
    body = r2 <= 1.0;
#else
    float top = hl + hw * se;
    if (abs(b) > hw || a < -hl || a > top) discard;
    body = (a + hl) / (top + hl) > (v_axis.z == 4.0 ? 0.55 : 0.85) * (1.0 - se);    // the roof
#endif
    vec3 col = body ? v_body.rgb * (sunny ? 1.0 : v_body.w) : v_stem.rgb * (sunny ? 1.0 : v_stem.w);
    f_colour = vec4(col + v_haze, 1.0);
    f_aux = body ? v_aux : vec4(v_aux.r - 1.0 / 255.0, v_aux.gba);
}
