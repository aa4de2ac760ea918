#version 330
// The shapes of far trees and buildings inside their point sprites, lit with a normal made up
// from the shape (a crown is a ball, a cone a cone), so that they are not flat discs. Compiled
// once per shape (SHAPE_CONE, SHAPE_BALL, SHAPE_BUILDING): a CPU rasteriser would otherwise
// run all three for every pixel. The shape's coordinates, colours, haze and whatever light is
// the same all over come worked out per sprite (sprite.vert.glsl); here only what changes
// across it. Normals are made of camera right R, up U, forward F and the vertical Z (R, U, F
// orthonormal), so their dot products with the sun and Z are sums of per-view constants.
#include common.glsl

flat in vec4 v_t;
flat in vec4 v_b;
flat in vec4 v_body;
flat in vec4 v_stem;
flat in vec4 v_haze;
out vec4 f_colour;

// light() for the normal (x R + y U - z F + k Z) / |...|
vec3 light_rufz(float x, float y, float z, float k, float occlusion, float sunlit) {
    float rz = x * u_right.z + y * u_up.z - z * u_forward.z;
    float inv = inversesqrt(x * x + y * y + z * z + k * k + 2.0 * k * rz);
    float sun = (x * u_sun_view.x + y * u_sun_view.y - z * u_sun_view.z + k * u_sun.z) * inv;
    return u_sunlight.rgb * (max(sun, 0.0) * sunlit) + u_skylight.rgb * ((0.55 + 0.45 * (rz + k) * inv) * occlusion);
}

void main() {
    vec3 pc = vec3(gl_PointCoord, 1.0);
    float t = dot(v_t.xyz, pc), b = dot(v_b.xyz, pc);
    vec3 col;
#if defined(SHAPE_CONE)                              // cone on a short trunk; t: 0 foot .. 1 top
    const float BASE = 0.12;
    float width = clamp((1.0 - t) * (1.0 / 0.88), 0.0, 1.0);     // the cone's half width at t
    float above = t - BASE;
    bool crown = (above > 0.0 && abs(b) < width) || b * b + v_t.w * above * above < 1.0;
    if (!crown && !(t > 0.0 && above < 0.0 && abs(b) < v_b.w)) discard;
    float nb = b / max(width, 0.3);
    col = (crown ? v_body.rgb : v_stem.rgb) * light_rufz(nb, 0.0, sqrt(max(1.0 - nb * nb, 0.0)), 0.6, 0.5 + 0.5 * t, v_body.w);
#elif defined(SHAPE_BALL)                            // ball crowns (bushes sit on the ground)
    float r2 = b * b + t * t;                         // t: na, along the axis from the centre
    bool crown = r2 <= 1.0;
    if (!crown && !(t > v_t.w && t < v_stem.w && abs(b) < v_b.w)) discard;
    col = crown ? v_body.rgb * light_rufz(b, t, sqrt(max(1.0 - r2, 0.0)), 0.35, 0.55 + 0.45 * (t * 0.5 + 0.5), v_body.w)
                : v_stem.rgb;
#else                                                // buildings: walls below, roof above
    if (abs(b) > 1.0 || t < 0.0 || t > 1.0) discard;
    col = t > v_t.w ? v_body.rgb : v_stem.rgb;
#endif
    f_colour = vec4(col + v_haze.rgb, 1.0);
}
