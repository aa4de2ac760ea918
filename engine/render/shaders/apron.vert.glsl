#version 330
// The ground beyond the landscape (see scene.apron_mesh), hazed per vertex.
#include common.glsl

in vec3 a_pos;
out vec3 v_world;
out vec4 v_haze;
flat out vec3 v_light;   // light on level ground: the same everywhere, worked out per vertex

void main() {
    v_light = light(vec3(0.0, 0.0, 1.0), 1.0, 1.0);
    v_world = a_pos;
    vec3 d = a_pos - u_eye.xyz;
    float dist = length(d);
    v_haze = vec4(haze_colour(d / dist), haze_amount(dist, a_pos.z - u_eye.z));
    gl_Position = u_vp * vec4(a_pos, 1.0);
}
