// Terrain lookups shared by both styles. One cell fetch per pixel: on a CPU rasteriser every
// texture fetch and every branch (both sides run) costs the whole screen.

uniform usampler2D u_cells;   // land use | changed << 7, sub-land-use shown, parcel bits, edge distance

in vec3 v_world;
in float v_ground;
in float v_fray;
in vec4 v_haze;

ivec2 cell_of(vec2 p) {
    int cols = int(u_grid.y), rows = int(u_grid.x);
    int c = clamp(int(floor(p.x / u_grid.z)), 0, cols - 1);
    int r = clamp(rows - 1 - int(floor(p.y / u_grid.z)), 0, rows - 1);
    return ivec2(c, r);
}

// the terrain normal of a surface_at() sample
vec3 surface_normal(vec4 surface) {
    vec2 n = surface.xy * 2.0 - 1.0;
    return vec3(n, sqrt(max(1.0 - dot(n, n), 0.0)));
}

// the cell under p; natural borders (forest edges, shores) frayed by noise
uvec4 terrain_cell(vec2 p) {
    vec2 j = vnoise2(p / 19.0) - 0.5;
    return texelFetch(u_cells, cell_of(p + j * (v_fray * 0.9 * u_grid.z)), 0);
}

// metres to the nearest side of the cell that is a parcel boundary (bits 0-3: W, E, S, N)
float parcel_edge_distance(vec2 p, uint bits) {
    vec2 f = fract(p / u_grid.z) * u_grid.z;
    float d = 1e3;
    d = (bits & 1u) != 0u ? min(d, f.x) : d;
    d = (bits & 2u) != 0u ? min(d, u_grid.z - f.x) : d;
    d = (bits & 4u) != 0u ? min(d, f.y) : d;
    d = (bits & 8u) != 0u ? min(d, u_grid.z - f.y) : d;
    return d;
}
