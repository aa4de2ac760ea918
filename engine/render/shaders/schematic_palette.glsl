// The schematic style's palette and codes, for any stage (schematic_common.glsl adds the
// fragment outputs). Aux: r = object id, g = normal (4 bits x, 4 bits y), b, a = log view
// depth (16 bits).

const vec3 PAPER = vec3(0.96, 0.95, 0.91);
const vec3 PALETTE[10] = vec3[10](
    vec3(0.80, 0.80, 0.78),   // no data
    vec3(0.80, 0.52, 0.48),   // artificial surfaces
    vec3(0.96, 0.91, 0.62),   // arable land
    vec3(0.91, 0.70, 0.42),   // permanent crops
    vec3(0.80, 0.88, 0.48),   // pastures
    vec3(0.38, 0.62, 0.36),   // forest
    vec3(0.72, 0.76, 0.56),   // shrubs and herbaceous vegetation
    vec3(0.56, 0.76, 0.62),   // semi-natural vegetation
    vec3(0.84, 0.83, 0.80),   // open spaces
    vec3(0.55, 0.76, 0.90));  // water bodies
const vec3 ROAD_RGB = vec3(0.98, 0.97, 0.93);   // roads: white carriageways, inked either side

const float DEPTH_LOG_RANGE = 12.3;   // ln(200 km / 1 m)
const float SMALL_PX = 16.0;          // trees and houses smaller than this get no outline

// three bands of light, so that relief reads without photographic shading
float banded(vec3 n) {
    float d = max(dot(n, u_sun.xyz), 0.0);
    return d < 0.25 ? 0.74 : (d < 0.6 ? 0.87 : 1.0);
}

// the aux codes of an object id, a normal and a view depth (m)
vec4 aux_codes(float id, vec3 n, float depth) {
    float code = clamp(log(max(depth, 1.0)) / DEPTH_LOG_RANGE, 0.0, 1.0) * 255.0;
    vec2 q = floor(clamp(n.xy * 0.5 + 0.5, 0.0, 0.999) * 16.0);
    return vec4(id / 255.0, (q.x * 16.0 + q.y) / 255.0, floor(code) / 255.0, fract(code));
}

// the paper shows through with distance: an illustration's aerial perspective
vec3 fade(vec3 col, float haze) {
    return mix(col, mix(PAPER, u_background.rgb, u_forward.w), 0.4 * haze);
}
