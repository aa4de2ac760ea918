#version 330
// Far trees and buildings as symbols: a triangle for a conifer, a disc on a stem for a broadleaf,
// a block with a roof for a building; light and shade as two flat halves. The shape's
// coordinates, colours, fade and outline codes come worked out per sprite (sprite.vert.glsl):
// here only the shape.
#include common.glsl
#include schematic_common.glsl

flat in vec4 v_t;
flat in vec4 v_b;
flat in vec4 v_body;
flat in vec4 v_stem;
flat in vec4 v_haze;
flat in vec4 v_aux;

void main() {
    vec3 pc = vec3(gl_PointCoord, 1.0);
    float t = dot(v_t.xyz, pc), b = dot(v_b.xyz, pc);
    bool sunny = v_haze.w * b > 0.0;
    bool body;
    float shade;
#if defined(SHAPE_CONE)                              // t: 0 foot .. 1 top
    const float BASE = 0.15;
    float above = t - BASE;
    body = (above > 0.0 && abs(b) < clamp((1.0 - t) * (1.0 / 0.85), 0.0, 1.0)) || b * b + v_t.w * above * above < 1.0;
    if (!body && !(t > 0.0 && above <= 0.0 && abs(b) < v_b.w)) discard;
    shade = body ? v_body.w : 1.0;
#elif defined(SHAPE_BALL)                            // t: along the axis from the crown's centre
    body = b * b + t * t <= 1.0;
    if (!body && !(t > v_t.w && t < v_stem.w && abs(b) < v_b.w)) discard;
    shade = body ? v_body.w : 1.0;
#else                                                // t: 0 foot .. 1 roof top
    if (abs(b) > 1.0 || t < 0.0 || t > 1.0) discard;
    body = t > v_t.w;                                // the roof
    shade = body ? 1.0 : v_stem.w;
#endif
    vec3 col = (body ? v_body.rgb : v_stem.rgb) * (sunny ? 1.0 : shade);
    f_colour = vec4(col + v_haze.rgb, 1.0);
    f_aux = body ? v_aux : vec4(v_aux.r - 1.0 / 255.0, v_aux.gba);
}
