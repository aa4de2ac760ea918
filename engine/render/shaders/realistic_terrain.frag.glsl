#version 330
// Realistic terrain. Branch-free on purpose (a CPU rasteriser runs both sides of every branch):
// each land use, crop and permanent crop picks its colour and pattern parameters from tables,
// and one pattern serves all: noise for growth and soil, rows or tramlines across the parcel,
// margins along parcel sides (grass strips, hedges, streets), rock and snow by height and slope,
// and water, which reflects the sky. Chunks without water, or below the tree line, are drawn by
// a build of this shader without those parts (TERRAIN_WATER, TERRAIN_ALPINE).
#include common.glsl
#include terrain_common.glsl

out vec4 f_colour;

// rgb, w = width of the row band (fraction of the period). Index: land use 0-9; 16 + crop
// (arable sub-land-use 0-28); 48 + permanent crop (0-9).
const vec4 COLOUR[64] = vec4[64](
    vec4(0.50, 0.50, 0.50, 0.5), vec4(0.55, 0.53, 0.50, 0.5), vec4(0.70, 0.66, 0.38, 0.5), vec4(0.44, 0.54, 0.27, 0.5),
    vec4(0.38, 0.53, 0.20, 0.5), vec4(0.11, 0.18, 0.07, 0.5), vec4(0.44, 0.46, 0.27, 0.5), vec4(0.36, 0.46, 0.23, 0.5),
    vec4(0.56, 0.54, 0.50, 0.5), vec4(0.05, 0.16, 0.20, 0.5), vec4(0.5), vec4(0.5), vec4(0.5), vec4(0.5), vec4(0.5), vec4(0.5),
    // arable crops: generic, soft wheat, durum, rye, barley, oats, grain maize, other cereals,
    vec4(0.70, 0.66, 0.38, 0.04), vec4(0.80, 0.72, 0.40, 0.04), vec4(0.82, 0.71, 0.38, 0.04), vec4(0.71, 0.68, 0.43, 0.04),
    vec4(0.85, 0.78, 0.50, 0.04), vec4(0.64, 0.68, 0.40, 0.04), vec4(0.26, 0.45, 0.16, 0.55), vec4(0.75, 0.70, 0.42, 0.04),
    // paddy rice, rape, sunflower, soya, other oils, pulses, potatoes, sugar beet,
    vec4(0.42, 0.60, 0.30, 0.04), vec4(0.70, 0.72, 0.26, 0.04), vec4(0.80, 0.68, 0.18, 0.55), vec4(0.38, 0.54, 0.24, 0.04),
    vec4(0.55, 0.60, 0.30, 0.04), vec4(0.47, 0.58, 0.28, 0.04), vec4(0.30, 0.44, 0.19, 0.55), vec4(0.27, 0.49, 0.21, 0.55),
    // flax and hemp, tobacco, other industrial, tomatoes, other vegetables, flowers, other crops, fodder maize,
    vec4(0.52, 0.56, 0.56, 0.04), vec4(0.34, 0.51, 0.24, 0.55), vec4(0.50, 0.58, 0.30, 0.04), vec4(0.40, 0.47, 0.22, 0.55),
    vec4(0.37, 0.51, 0.27, 0.55), vec4(0.78, 0.56, 0.56, 0.55), vec4(0.55, 0.60, 0.35, 0.04), vec4(0.28, 0.47, 0.17, 0.55),
    // fodder roots, fodder other, set aside, non-food set aside, fallow
    vec4(0.30, 0.47, 0.22, 0.55), vec4(0.44, 0.60, 0.27, 0.04), vec4(0.56, 0.58, 0.35, 0.04), vec4(0.66, 0.62, 0.36, 0.04),
    vec4(0.56, 0.46, 0.33, 0.04), vec4(0.5), vec4(0.5), vec4(0.5),
    // permanent crops: generic, olives for oil, apples, other fruit, citrus, table grapes, table olives, wine, other wine, nurseries
    vec4(0.44, 0.54, 0.27, 0.35), vec4(0.62, 0.56, 0.43, 0.5), vec4(0.44, 0.54, 0.27, 0.35), vec4(0.44, 0.54, 0.27, 0.35),
    vec4(0.50, 0.52, 0.33, 0.35), vec4(0.36, 0.44, 0.22, 0.42), vec4(0.62, 0.56, 0.43, 0.5), vec4(0.36, 0.44, 0.22, 0.42),
    vec4(0.36, 0.44, 0.22, 0.42), vec4(0.40, 0.48, 0.26, 0.5), vec4(0.5), vec4(0.5), vec4(0.5), vec4(0.5), vec4(0.5), vec4(0.5));

// noise scale (m), noise contrast, row period (m), row contrast (negative: darker bands)
const vec4 CEREAL = vec4(35.0, 0.09, 18.0, -0.25), ROWS = vec4(30.0, 0.08, 0.75, 0.35), NONE = vec4(20.0, 0.1, 1.0, 0.0);
const vec4 PATTERN[64] = vec4[64](
    NONE, vec4(6.0, 0.15, 1.0, 0.0), CEREAL, NONE, vec4(40.0, 0.22, 1.0, 0.0), vec4(5.0, 0.45, 1.0, 0.0),
    vec4(10.0, 0.3, 1.0, 0.0), vec4(14.0, 0.25, 1.0, 0.0), vec4(14.0, 0.25, 1.0, 0.0), vec4(9.0, 0.0, 1.0, 0.0),
    NONE, NONE, NONE, NONE, NONE, NONE,
    CEREAL, CEREAL, CEREAL, CEREAL, CEREAL, CEREAL, ROWS, CEREAL,
    CEREAL, CEREAL, ROWS, CEREAL, CEREAL, CEREAL, ROWS, ROWS,
    CEREAL, ROWS, CEREAL, ROWS, ROWS, ROWS, CEREAL, ROWS,
    ROWS, CEREAL, vec4(25.0, 0.15, 18.0, 0.0), vec4(25.0, 0.15, 18.0, 0.0), vec4(15.0, 0.2, 1.0, 0.0), NONE, NONE, NONE,
    vec4(9.0, 0.1, 6.67, 0.2), vec4(9.0, 0.2, 1.0, 0.0), vec4(9.0, 0.1, 6.67, 0.2), vec4(9.0, 0.1, 6.67, 0.2),
    vec4(9.0, 0.1, 6.67, 0.2), vec4(9.0, 0.1, 2.5, 0.55), vec4(9.0, 0.2, 1.0, 0.0), vec4(9.0, 0.1, 2.5, 0.55),
    vec4(9.0, 0.1, 2.5, 0.55), vec4(9.0, 0.1, 1.6, 0.35), NONE, NONE, NONE, NONE, NONE, NONE);

const vec3 ASPHALT = vec3(0.30, 0.30, 0.31);

// parcel margins per land use: rgb, width (m): field grass strips, hedges, streets
const vec4 MARGIN[10] = vec4[10](
    vec4(0.0), vec4(0.34, 0.34, 0.36, 3.0), vec4(0.42, 0.50, 0.25, 1.2), vec4(0.42, 0.50, 0.25, 1.0),
    vec4(0.20, 0.29, 0.11, 1.8), vec4(0.0), vec4(0.0), vec4(0.0), vec4(0.0), vec4(0.0));

void main() {
    vec2 p = v_world.xy;
    float fp = max(length(fwidth(p)), 1e-3);   // metres per pixel
    vec4 surface = surface_at(p);
    vec3 n = surface_normal(surface);
    float slope = 1.0 - n.z;                    // 0 flat .. ~0.3 at 45 degrees
    ivec2 ij;
    uvec4 cell = terrain_cell(p, ij);
    bool on_road = (cell.r & 127u) == 10u;
    float road = on_road ? road_cover(p, ij, cell.b, fp) : road_corner_cover(p, ij, cell.a >> 4, fp);
    // a road cell is its verge's land use (generic, without parcels) beneath the carriageway
    uint lu = on_road ? cell.g : cell.r & 127u;
    uint crop = on_road ? 0u : cell.g;
    uint bits = on_road ? 0u : cell.b;
    bool changed = (cell.r & 128u) != 0u;
    int idx = lu == 2u ? 16 + int(crop) : (lu == 3u ? 48 + int(crop) : int(lu));
    vec4 C = COLOUR[idx], P = PATTERN[idx], M = MARGIN[lu];
    float shade = float(bits >> 5) / 7.0;

    float noise = fbm(p / P.x, fp / P.x);
    vec3 col = C.rgb * (1.0 + 2.0 * P.y * (noise - 0.5)) * (0.93 + 0.14 * shade);
    float across = (bits & 16u) != 0u ? p.x : p.y;
    col *= 1.0 + P.w * (stripes(across / P.z, C.w, fp / P.z) - C.w);
    // gardens among the houses, greener towards the edge of town
    col = mix(col, vec3(0.33, 0.45, 0.21), (lu == 1u ? 1.0 : 0.0) * smoothstep(0.5, 0.62, noise) * ((cell.a & 15u) < 2u ? 0.9 : 0.5));
    // a margin of width M.w: the share of the pixel it covers
    float margin = clamp((M.w - parcel_edge_distance(p, bits)) / fp + 0.5, 0.0, 1.0) * clamp(2.0 * M.w / fp, 0.0, 1.0);
    col = mix(col, M.rgb, 0.75 * margin * step(0.01, M.w));
    // the carriageway: asphalt, a little worn
    col = mix(col, ASPHALT * (0.92 + 0.16 * noise), road);

    // open land: rock, lighter scree on the steeper ground
    vec3 rock = vec3(0.55, 0.53, 0.50) * (0.85 + 0.3 * noise);
    rock = mix(rock, vec3(0.70, 0.68, 0.64), smoothstep(0.3, 0.5, slope) * 0.5);
    col = lu == 8u ? mix(rock, col, 0.25) : col;
#ifdef TERRAIN_ALPINE
    // above the tree line: alpine meadow, then rock on the steeper ground, then snow
    float alpine = smoothstep(u_grid.w - 60.0, u_grid.w + 120.0, v_ground + 60.0 * (noise - 0.5));
    alpine *= (lu == 4u || lu == 6u || lu == 7u) ? 1.0 : 0.0;   // forest stays forest: its legend says so
    col = mix(col, mix(vec3(0.47, 0.52, 0.30), rock, smoothstep(0.05, 0.25, slope)), alpine);
    float snow = smoothstep(u_grid.w + 650.0, u_grid.w + 800.0, v_ground + 80.0 * noise) * (1.0 - smoothstep(0.25, 0.4, slope));
    col = mix(col, vec3(0.93, 0.95, 0.98), snow);
#endif

    bool mark = u_right.w > 0.5 && changed;
#ifdef TERRAIN_WATER
    // water: still, with a little ripple, reflecting the sky
    vec3 view = normalize(v_world - u_eye.xyz);
    float ripple = 0.035 * clamp(1.0 - fp / 1.5, 0.0, 1.0);   // none where it would alias
    vec3 wn = normalize(vec3(ripple * sin(p.x * 0.9 + 2.0 * noise * 6.283), ripple * sin(p.y * 0.7 + noise * 6.283), 1.0));
    vec3 refl = reflect(view, wn);
    float fresnel = 0.03 + 0.97 * pow(1.0 - max(-dot(view, wn), 0.0), 5.0);
    vec3 sky = u_forward.w > 0.5 ? u_background.rgb : mix(u_horizon.rgb, u_zenith.rgb, sqrt(clamp(refl.z, 0.0, 1.0)));
    vec3 deep = mix(vec3(0.12, 0.25, 0.24), vec3(0.04, 0.12, 0.18), clamp(float(cell.a & 15u) / 4.0, 0.0, 1.0));
    vec3 lake = mix(deep * (0.5 + 0.5 * u_sun.w) * (0.85 + 0.3 * noise), sky, fresnel)
              + u_sun_rgb.rgb * pow(max(dot(refl, u_sun.xyz), 0.0), 300.0) * 2.0 * u_sun.w;
    float wet = lu == 9u ? 1.0 : 0.0;
#endif

    if (v_world.z < v_ground - 1.0) col = vec3(0.36, 0.30, 0.24);   // the landscape's cut edge
    col = mark ? u_changed.rgb : col;
    col *= light(n, lu == 5u ? 0.75 : 1.0, surface.b);   // forest ground: a canopy, where sprites thin out
#ifdef TERRAIN_WATER
    col = mix(col, lake, mark ? 0.0 : wet);
#endif
    f_colour = vec4(mix(col, v_haze.rgb, v_haze.a), 1.0);
}
