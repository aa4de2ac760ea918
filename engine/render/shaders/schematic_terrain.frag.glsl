#version 330
// Schematic terrain: one flat colour per land use, a faint pattern per parcel (fields read as
// fields), banded light; the outline pass draws land-use borders from the ids.
#include common.glsl
#include terrain_common.glsl
#include schematic_common.glsl

void main() {
    vec2 p = v_world.xy;
    float fp = max(length(fwidth(p)), 1e-3);
    vec3 n = surface_normal(surface_at(p));
    ivec2 ij;
    uvec4 cell = terrain_cell(p, ij);
    bool on_road = (cell.r & 127u) == 10u;
    float road = on_road ? road_cover(p, ij, cell.b, fp) : road_corner_cover(p, ij, cell.a >> 4, fp);
    uint lu = on_road ? cell.g : cell.r & 127u;   // a road cell: its verge's land use beneath
    uint bits = on_road ? 0u : cell.b;
    bool mark = u_right.w > 0.5 && (cell.r & 128u) != 0u;
    vec3 col = PALETTE[lu] * (0.95 + 0.1 * float(bits >> 5) / 7.0);
    // parcel sides as thin pencil lines, fading out where they would crowd
    float d = parcel_edge_distance(p, bits);
    float line = (1.0 - smoothstep(0.0, 1.5 * fp, d)) * clamp(6.0 / fp, 0.0, 1.0);
    col *= 1.0 - 0.22 * line * ((lu >= 1u && lu <= 4u) ? 1.0 : 0.0);
    col = mix(col, ROAD_RGB, road);   // the carriageway, its sides inked (its own id)
    col = mark ? u_changed.rgb : col;
    col *= banded(n);
    f_colour = vec4(fade(col, v_haze.a), 1.0);
    f_aux = pack_aux(float(mark ? 16u + lu : (road > 0.5 ? 10u : lu)), n);
}
