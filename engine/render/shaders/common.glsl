// Shared by every program: the per-view uniform block, hashing, noise, sky and haze.
// Integer hashes (not sin()) so that patterns are stable across drivers.

layout(std140) uniform View {
    mat4 u_vp;
    mat4 u_inv_vp;
    vec4 u_eye;          // xyz eye, w focal length in pixels
    vec4 u_sun;          // xyz towards the sun, w light strength (dusk < 1)
    vec4 u_sun_rgb;      // rgb sunlight, w ambient strength
    vec4 u_zenith;       // rgb sky at the zenith, w the sun's glow in the sky (0 once it has set)
    vec4 u_horizon;      // rgb sky at the horizon, w visibility (m) for haze
    vec4 u_grid;         // rows, cols, cellsize, tree line
    vec4 u_screen;       // width, height, 1 / width, 1 / height
    vec4 u_right;        // camera right (world), w highlight on (1) / off (0)
    vec4 u_up;           // camera up (world), w near plane
    vec4 u_forward;      // camera forward (world), w 1 when a background colour replaces the sky
    vec4 u_background;   // rgb background colour
    vec4 u_changed;      // rgb of changed cells
    vec4 u_sunlight;     // rgb sunlight times light strength: light()'s factors, worked out once
    vec4 u_skylight;     // rgb sky light times ambient strength
    vec4 u_sun_view;     // the sun's direction along camera right, up, forward (sprite normals)
};

uint hash_u(uint x) {
    x ^= x >> 16; x *= 0x7feb352du;
    x ^= x >> 15; x *= 0x846ca68bu;
    x ^= x >> 16;
    return x;
}

float hash2(ivec2 p) {
    return float(hash_u(uint(p.x) * 1597334677u ^ hash_u(uint(p.y) + 0x9e3779b9u)) >> 8) / 16777216.0;
}

// value noise in [0, 1]
float vnoise(vec2 p) {
    vec2 i = floor(p), f = fract(p);
    vec2 w = f * f * (3.0 - 2.0 * f);
    ivec2 q = ivec2(i);
    float a = hash2(q), b = hash2(q + ivec2(1, 0));
    float c = hash2(q + ivec2(0, 1)), d = hash2(q + ivec2(1, 1));
    return mix(mix(a, b, w.x), mix(c, d, w.x), w.y);
}

// two independent value noises at once (one set of lattice hashes)
vec2 vnoise2(vec2 p) {
    vec2 i = floor(p), f = fract(p);
    vec2 w = f * f * (3.0 - 2.0 * f);
    ivec2 q = ivec2(i);
    uint a = hash_u(uint(q.x) * 1597334677u ^ hash_u(uint(q.y) + 0x9e3779b9u));
    uint b = hash_u(uint(q.x + 1) * 1597334677u ^ hash_u(uint(q.y) + 0x9e3779b9u));
    uint c = hash_u(uint(q.x) * 1597334677u ^ hash_u(uint(q.y + 1) + 0x9e3779b9u));
    uint d = hash_u(uint(q.x + 1) * 1597334677u ^ hash_u(uint(q.y + 1) + 0x9e3779b9u));
    vec4 lo = vec4(uvec4(a, b, c, d) & 0xffffu) / 65535.0;
    vec4 hi = vec4(uvec4(a, b, c, d) >> 16) / 65535.0;
    return vec2(mix(mix(lo.x, lo.y, w.x), mix(lo.z, lo.w, w.x), w.y),
                mix(mix(hi.x, hi.y, w.x), mix(hi.z, hi.w, w.x), w.y));
}

// fractal noise whose finest octave stays above the pixel footprint (no shimmering)
float fbm(vec2 p, float footprint) {
    float sum = 0.0, amp = 0.5, norm = 0.0;
    for (int i = 0; i < 3; i++) {
        float fade = clamp(1.5 - footprint * 2.0, 0.0, 1.0);
        sum += amp * mix(0.5, vnoise(p), fade);
        norm += amp;
        p *= 2.03; footprint *= 2.03; amp *= 0.5;
    }
    return sum / norm;
}

// stripes of period 1 along t: 1 on the band of the given width, filtered by the footprint
float stripes(float t, float width, float footprint) {
    float f = fract(t);
    float band = smoothstep(0.0, max(footprint, 1e-3), f) * (1.0 - smoothstep(width, width + max(footprint, 1e-3), f));
    return mix(band, width, clamp(footprint * 1.5 - 0.5, 0.0, 1.0));
}

vec3 sky_colour(vec3 dir) {
    float e = clamp(dir.z, 0.0, 1.0);
    vec3 col = mix(u_horizon.rgb, u_zenith.rgb, sqrt(e) * (1.15 - 0.15 * e));
    float s = max(dot(dir, u_sun.xyz), 0.0);
    float s2 = s * s, s8 = s2 * s2 * s2 * s2;
    col += u_sun_rgb.rgb * (u_zenith.w * (0.22 * s8 * s2 + 0.7 * pow(s, 600.0)));
    return mix(col, u_background.rgb, u_forward.w);
}

// the colour far things fade into: the sky at the horizon, in that direction
vec3 haze_colour(vec3 dir) {
    float s = max(dot(normalize(vec3(dir.xy, 1e-4)), u_sun.xyz), 0.0);
    float s2 = s * s;
    return mix(u_horizon.rgb + u_sun_rgb.rgb * (0.12 * u_zenith.w * s2 * s2 * s2), u_background.rgb, u_forward.w);
}

// The ground's surface at p, one texture for one filtered fetch: the terrain normal's x and y
// (0..1 for -1..1) at full resolution, whatever the mesh detail, and in b 1 where the sun
// reaches the ground, 0 in the shadow of terrain, forest or houses.
uniform sampler2D u_surface;
vec4 surface_at(vec2 p) {
    return textureLod(u_surface, vec2(p.x / (u_grid.y * u_grid.z), 1.0 - p.y / (u_grid.x * u_grid.z)), 0.0);
}

float sunlit_at(vec2 p) {
    return surface_at(p).b;
}

float haze_amount(float dist, float height_above_eye) {
    // thinner air higher up; a little haze even close by for depth
    float density = 1.0 / u_horizon.w;
    return 1.0 - exp(-dist * density * exp(-max(height_above_eye, -400.0) / 2500.0));
}

// sun + sky light on a surface with normal n (world); sunlit 0 in shadow .. 1
vec3 light(vec3 n, float occlusion, float sunlit) {
    return u_sunlight.rgb * (max(dot(n, u_sun.xyz), 0.0) * sunlit) + u_skylight.rgb * ((0.55 + 0.45 * n.z) * occlusion);
}
