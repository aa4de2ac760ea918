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

// the cell under p (its index in ij); natural borders (forest edges, shores) frayed by noise
uvec4 terrain_cell(vec2 p, out ivec2 ij) {
    vec2 j = vnoise2(p / 19.0) - 0.5;
    ij = cell_of(p + j * (v_fray * 0.9 * u_grid.z));
    return texelFetch(u_cells, ij, 0);
}

// Roads (land use 10 in the cell texture; g: the land use of the verge, b: the links to the
// neighbours E, NE, N, NW, W, SW, S, SE): the share of the pixel at p that the carriageway,
// ROAD_HALF_WIDTH either side of the lines from the cell's centre to its linked neighbours',
// covers. Eight segments, branch-free.
const float ROAD_HALF_WIDTH = 3.5;
const vec2 ROAD_DIR[8] = vec2[8](vec2(1.0, 0.0), vec2(1.0, 1.0), vec2(0.0, 1.0), vec2(-1.0, 1.0),
                                 vec2(-1.0, 0.0), vec2(-1.0, -1.0), vec2(0.0, -1.0), vec2(1.0, -1.0));
float road_cover(vec2 p, ivec2 ij, uint links, float fp) {
    vec2 q = p - vec2(float(ij.x) + 0.5, float(int(u_grid.x) - ij.y) - 0.5) * u_grid.z;
    float d = length(q);                          // no link: a turning circle
    for (int k = 0; k < 8; k++) {
        vec2 s = ROAD_DIR[k] * u_grid.z;
        float t = clamp(dot(q, s) / dot(s, s), 0.0, 1.0);
        d = ((links >> uint(k)) & 1u) != 0u ? min(d, length(q - s * t)) : d;
    }
    return clamp((ROAD_HALF_WIDTH - d) / fp + 0.5, 0.0, 1.0);
}

// The carriageway where a diagonal road link passes a corner of this (non-road) cell: the
// corners' bits (NE, NW, SW, SE) are the high nibble of the cell's alpha.
float road_corner_cover(vec2 p, ivec2 ij, uint corners, float fp) {
    vec2 q = (p - vec2(float(ij.x) + 0.5, float(int(u_grid.x) - ij.y) - 0.5) * u_grid.z) / u_grid.z;
    float d = 1e3;
    // the link through a corner runs along the other diagonal: distance to it, in cells
    d = (corners & 1u) != 0u ? min(d, abs(q.x + q.y - 1.0)) : d;   // NE
    d = (corners & 2u) != 0u ? min(d, abs(q.y - q.x - 1.0)) : d;   // NW
    d = (corners & 4u) != 0u ? min(d, abs(q.x + q.y + 1.0)) : d;   // SW
    d = (corners & 8u) != 0u ? min(d, abs(q.x - q.y - 1.0)) : d;   // SE
    return clamp((ROAD_HALF_WIDTH - d * u_grid.z * 0.70710678) / fp + 0.5, 0.0, 1.0);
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
