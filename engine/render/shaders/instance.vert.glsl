#version 330
// Instanced meshes of trees and buildings near the observer. Unit meshes are scaled per
// instance: trees by crown radius and height (crown vertices jittered so no two trees are
// alike), buildings by half length, half width and wall height, turned by their yaw.
#include common.glsl

in vec3 m_pos;      // unit mesh
in vec3 m_nrm;
in float m_part;    // trees: 0 trunk, 1 crown; buildings: 0 walls, 1 roof
in vec4 i_pos_h;    // x, y, z, height
in vec4 i_shape;    // radius, half length, yaw, kind
in vec4 i_look;     // tint, changed, rank, -

uniform int u_group;   // 0 conifer, 1 broadleaf, 2 house, 3 block

out vec3 v_world;
out vec3 v_normal;
out vec3 v_local;      // metres in the object's frame (buildings: windows)
flat out vec4 v_look;
flat out float v_kind;
out float v_part;
out float v_up;        // 0 at the foot .. 1 at the top (crown shading)
out vec4 v_haze;
out float v_sunlit;      // 0 in a cast shadow
out float v_pixels;     // the object's size on screen

void main() {
    float h = i_pos_h.w, r = i_shape.x;
    vec3 p = m_pos, local, nscale;
    if (u_group <= 1) {
        if (m_part > 0.5) {   // crowns: each tree its own irregular shape
            uint seed = hash_u(uint(gl_VertexID) * 7919u + uint(i_look.x * 65535.0));
            p.xy *= 0.85 + 0.3 * float(seed >> 8) / 16777216.0;
        }
        local = p * vec3(r, r, h);
        nscale = vec3(r, r, h);
    } else {                  // unit walls z 0..1, a house's ridge at z = 2
        float roof = (u_group == 2) ? r * 0.75 : 0.0;
        local = vec3(p.x * i_shape.y, p.y * r, p.z <= 1.0 ? p.z * h : h + (p.z - 1.0) * roof);
        nscale = vec3(i_shape.y, r, (m_part > 0.5 && u_group == 2) ? roof : h);
    }
    vec3 n = m_nrm / nscale;
    float c = cos(i_shape.z), s = sin(i_shape.z);
    mat2 turn = mat2(c, s, -s, c);
    vec3 world = i_pos_h.xyz + vec3(turn * local.xy, local.z);
    v_world = world;
    v_normal = normalize(vec3(turn * n.xy, n.z));
    v_local = local;
    v_look = i_look;
    v_kind = i_shape.w;
    v_part = m_part;
    v_up = m_pos.z;
    vec3 d = world - u_eye.xyz;
    v_sunlit = sunlit_at(world.xy);
    v_haze = vec4(haze_colour(d / length(d)), haze_amount(length(d), world.z - u_eye.z));
    gl_Position = u_vp * vec4(world, 1.0);
    v_pixels = (h + r) * u_eye.w / max(gl_Position.w, 1e-3);
}
