#version 330
// Outlines: where the object id changes, the depth jumps or the surface turns sharply between a
// pixel and its right or upper neighbour, draw ink. Ids of small symbols (>= 96) give no ink.
#include common.glsl

uniform sampler2D u_colour;
uniform sampler2D u_aux;
in vec2 v_ndc;
out vec4 f_colour;

const float DEPTH_LOG_RANGE = 12.3;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec2 size = textureSize(u_aux, 0) - 1;
    vec4 c = texelFetch(u_aux, p, 0);
    vec4 r = texelFetch(u_aux, min(p + ivec2(1, 0), size), 0);
    vec4 u = texelFetch(u_aux, min(p + ivec2(0, 1), size), 0);
    vec3 ids = floor(vec3(c.r, r.r, u.r) * 255.0 + 0.5);
    vec3 small = step(96.0, ids);
    ids -= 64.0 * small;
    float depth_c = (c.b * 255.0 + c.a) / 255.0;
    float dr = abs((r.b * 255.0 + r.a) / 255.0 - depth_c) * DEPTH_LOG_RANGE;   // relative jump
    float du = abs((u.b * 255.0 + u.a) / 255.0 - depth_c) * DEPTH_LOG_RANGE;
    vec3 ng = floor(vec3(c.g, r.g, u.g) * 255.0 + 0.5);
    vec2 nc = vec2(floor(ng.x / 16.0), mod(ng.x, 16.0));
    vec2 nr = vec2(floor(ng.y / 16.0), mod(ng.y, 16.0));
    vec2 nu = vec2(floor(ng.z / 16.0), mod(ng.z, 16.0));
    float turn = max(dot(abs(nc - nr), vec2(1.0)), dot(abs(nc - nu), vec2(1.0)));
    float id_edge = (ids.x != ids.y || ids.x != ids.z) ? 1.0 : 0.0;
    float ink = max(id_edge, max(smoothstep(0.03, 0.08, max(dr, du)), smoothstep(5.0, 8.0, turn)));
    ink *= 1.0 - max(small.x, max(small.y, small.z));
    vec3 col = texelFetch(u_colour, p, 0).rgb;
    f_colour = vec4(mix(col, vec3(0.16, 0.15, 0.14), 0.85 * ink), 1.0);
}
