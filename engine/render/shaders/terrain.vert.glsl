#version 330
// Terrain positions from vertex ids: id = row * cols + col; ids from SKIRT up are the same
// vertices lowered into a skirt that hides cracks between chunks of different detail.
// Per vertex (not per pixel, which a CPU rasteriser pays dearly for): the haze and how much
// land-use borders may fray here.
#include common.glsl

uniform sampler2D u_heights;
uniform usampler2D u_cells;
const int SKIRT = 1 << 30;

out vec3 v_world;
out float v_ground;    // terrain height (the skirt's own z is lower)
out float v_fray;      // 1 where the vertex's land use has natural borders
out vec4 v_haze;       // haze colour, amount

void main() {
    int id = gl_VertexID;
    float drop = 0.0;
    if (id >= SKIRT) { id -= SKIRT; drop = 4.0 * u_grid.z; }
    int cols = int(u_grid.y), rows = int(u_grid.x);
    int r = id / cols, c = id - r * cols;
    float h = texelFetch(u_heights, ivec2(c, r), 0).r;
    uint lu = texelFetch(u_cells, ivec2(c, r), 0).r & 127u;
    v_fray = lu >= 4u && lu <= 9u ? 1.0 : 0.0;   // pastures, forest, shrubs, semi-natural, open, water
    v_ground = h;
    v_world = vec3((float(c) + 0.5) * u_grid.z, (float(rows - r) - 0.5) * u_grid.z, h - drop);
    vec3 d = v_world - u_eye.xyz;
    float dist = length(d);
    v_haze = vec4(haze_colour(d / dist), haze_amount(dist, v_world.z - u_eye.z));
    gl_Position = u_vp * vec4(v_world, 1.0);
}
