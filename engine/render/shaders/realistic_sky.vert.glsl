#version 330
// The realistic sky: one triangle over the whole screen, on the far plane (drawn last, it fills
// what nothing hid), with the far-plane point of each corner, which is linear over the screen.
#include common.glsl

noperspective out vec4 v_far;

void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2)) * 2.0 - 1.0;
    v_far = u_inv_vp * vec4(p, 1.0, 1.0);
    gl_Position = vec4(p, 1.0, 1.0);
}
