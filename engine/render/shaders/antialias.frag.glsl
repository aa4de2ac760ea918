#version 330
// Anti-aliasing as one post pass over the finished image, after the simple form of FXAA
// (Lottes 2009): the luma gradient over the four diagonal neighbours gives the direction of an
// edge through the pixel, and the pixel becomes the mean of two samples along that edge, up
// to SPAN / 3 pixels each way for an edge near the horizontal or vertical (where the staircase
// steps are longest), so that a staircase becomes a ramp. Where nothing changes the direction
// is zero and every sample is the pixel itself: flat areas come out exactly as they went in.
//
// Unlike a multisample framebuffer this smooths every edge: triangles, the sprites' shapes cut
// out in their fragment shader, and the schematic style's ink, which is decided per pixel from
// exact ids before this pass. The cost is flat per pixel (llvmpipe runs both sides of a branch,
// so FXAA's edge search would be paid everywhere): five texel fetches and two filtered taps.
// FXAA's four taps (at 1/6 and 1/2 of the span each way, the wide mean of all four, the narrow
// one of the inner two) became two at their mean distance, 1/3, and the narrow fallback the
// mean of those and the pixel: a quarter less time on llvmpipe, edges as smooth (benchmarks/edges.py).

uniform sampler2D u_colour;   // the finished image, linearly filtered, clamped at the border
in vec2 v_ndc;
out vec4 f_colour;

const float SPAN = 8.0;               // pixels along the edge at most, each way
const float DAMPING_SHARE = 1.0 / 8.0;   // short spans where the neighbourhood is bright ...
const float DAMPING_MIN = 1.0 / 128.0;   // ... and never a division by zero

float luma(vec3 c) { return dot(c, vec3(0.299, 0.587, 0.114)); }

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec2 size = textureSize(u_colour, 0);
    ivec2 last = size - 1;
    vec3 centre = texelFetch(u_colour, p, 0).rgb;
    float m = luma(centre);
    float nw = luma(texelFetch(u_colour, clamp(p + ivec2(-1, 1), ivec2(0), last), 0).rgb);
    float ne = luma(texelFetch(u_colour, clamp(p + ivec2(1, 1), ivec2(0), last), 0).rgb);
    float sw = luma(texelFetch(u_colour, clamp(p + ivec2(-1, -1), ivec2(0), last), 0).rgb);
    float se = luma(texelFetch(u_colour, clamp(p + ivec2(1, -1), ivec2(0), last), 0).rgb);
    float lo = min(m, min(min(nw, ne), min(sw, se)));
    float hi = max(m, max(max(nw, ne), max(sw, se)));

    // the gradient (x east, y north) and the edge across it
    vec2 gradient = vec2((ne + se) - (nw + sw), (nw + ne) - (sw + se));
    vec2 along = vec2(-gradient.y, gradient.x);
    float damping = max((nw + ne + sw + se) * 0.25 * DAMPING_SHARE, DAMPING_MIN);
    vec2 texel = 1.0 / vec2(size);
    vec2 span = clamp(along / (min(abs(along.x), abs(along.y)) + damping), -SPAN, SPAN) * texel;

    vec2 uv = (vec2(p) + 0.5) * texel;
    vec3 far = 0.5 * (texture(u_colour, uv - span / 3.0).rgb + texture(u_colour, uv + span / 3.0).rgb);
    vec3 near = 0.5 * (centre + far);
    // the mean may have reached past the edge into something else: keep the narrow one then
    float l = luma(far);
    f_colour = vec4(l < lo || l > hi ? near : far, 1.0);
}
