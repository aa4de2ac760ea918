#version 330
// Outlines: where the object id changes, the depth jumps or the surface turns sharply between a
// pixel and its right or upper neighbour, ink, blended onto the colour pass (alpha = ink
// share). Ids of small symbols (>= 96) give no ink.
#include common.glsl

uniform sampler2D u_aux;
in vec2 v_ndc;
out vec4 f_colour;

const float DEPTH_LOG_RANGE = 12.3;
const vec3 INK = vec3(0.16, 0.15, 0.14);

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec2 size = textureSize(u_aux, 0) - 1;
    vec4 c = texelFetch(u_aux, p, 0);
    vec4 r = texelFetch(u_aux, min(p + ivec2(1, 0), size), 0);
    vec4 u = texelFetch(u_aux, min(p + ivec2(0, 1), size), 0);
    // no ink at all where one of the three is a small symbol (id >= 96, codes are k / 255), so
    // the ids can be compared as they are (a small symbol's marker need not come off)
    float plain = max(c.r, max(r.r, u.r)) > 95.5 / 255.0 ? 0.0 : 1.0;
    float id_edge = (c.r != r.r || c.r != u.r) ? 1.0 : 0.0;
    float depth_c = c.b * 255.0 + c.a;                                       // log depth * 255
    float jump = max(abs(r.b * 255.0 + r.a - depth_c), abs(u.b * 255.0 + u.a - depth_c)) * (DEPTH_LOG_RANGE / 255.0);
    // normals as 4 + 4 bits: the larger L1 distance to the neighbours
    uvec3 ng = uvec3(vec3(c.g, r.g, u.g) * 255.0 + 0.5);
    ivec3 nx = ivec3(ng >> 4u), ny = ivec3(ng & 15u);
    int turn = max(abs(nx.x - nx.y) + abs(ny.x - ny.y), abs(nx.x - nx.z) + abs(ny.x - ny.z));
    float ink = max(id_edge, max(smoothstep(0.03, 0.08, jump), smoothstep(5.0, 8.0, float(turn))));
    f_colour = vec4(INK, 0.85 * ink * plain);
}
