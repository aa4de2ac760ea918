#version 330
// The shapes of far trees and buildings inside their point sprites, lit with a normal made up
// from the shape (a crown is a ball, a cone a cone), so that they are not flat discs. Compiled
// once per shape (SHAPE_CONE, SHAPE_BALL, SHAPE_BUILDING): a CPU rasteriser would otherwise
// run all three for every pixel. Colours, haze and light come worked out per sprite
// (sprite.vert.glsl); here only what changes across it.
#include common.glsl

flat in vec4 v_axis;
flat in vec4 v_size;
flat in vec4 v_body;
flat in vec4 v_stem;
flat in vec3 v_haze;
out vec4 f_colour;

void main() {
    vec2 q = vec2(gl_PointCoord.x * 2.0 - 1.0, 1.0 - gl_PointCoord.y * 2.0);
    float a = dot(q, v_axis.xy), b = dot(q, vec2(v_axis.y, -v_axis.x));
    float hl = max(v_size.x, 1e-3), hw = max(v_size.y, 1e-3), se = v_size.z;
    float t = (a + hl) / (2.0 * hl);                 // 0 at the foot, 1 at the top
    vec3 col, n;
    float occlusion = 1.0;
#if defined(SHAPE_CONE)                              // cone on a short trunk
    {
        float foot = -hl + 0.24 * hl;
        float half_w = hw * clamp((1.0 - t) / 0.88, 0.0, 1.0);
        float ell = (b * b) / (hw * hw) + pow((a - foot) / max(hw * se, 1e-3), 2.0);
        bool crown = (t > 0.12 && abs(b) < half_w) || ell < 1.0;
        if (!crown && !(t > 0.0 && t < 0.12 && abs(b) < 0.1 * hw + 0.02)) discard;
        col = crown ? v_body.rgb : v_stem.rgb;
        float nb = b / max(half_w, hw * 0.3);
        n = normalize(u_right.xyz * nb + vec3(0.0, 0.0, 0.6) - u_forward.xyz * sqrt(max(1.0 - nb * nb, 0.0)));
        occlusion = 0.5 + 0.5 * t;
    }
#elif defined(SHAPE_BALL)                            // ball crowns (bushes sit on the ground)
    {
        bool bush = v_axis.z == 2.0;
        float ca = bush ? 0.0 : -hl + 1.24 * hl;
        float sa = sqrt(pow(bush ? hl : 0.76 * hl, 2.0) + pow(hw * se, 2.0));
        float nb = b / hw, na = (a - ca) / max(sa, 1e-3);
        float r2 = nb * nb + na * na;
        bool crown = r2 <= 1.0;
        if (!crown && !(!bush && t > 0.0 && t < 0.5 && abs(b) < 0.12 * hw + 0.02)) discard;
        col = crown ? v_body.rgb : v_stem.rgb;
        n = crown ? normalize(u_right.xyz * nb + u_up.xyz * na - u_forward.xyz * sqrt(max(1.0 - r2, 0.0)) + vec3(0.0, 0.0, 0.35))
                  : -u_forward.xyz;
        occlusion = crown ? 0.55 + 0.45 * (na * 0.5 + 0.5) : 1.0;
    }
#else                                                // buildings: walls below, roof above
    {
        float roof_from = v_axis.z == 4.0 ? 0.55 : 0.85;
        float top = hl + hw * se;
        if (abs(b) > hw || a < -hl || a > top) discard;
        bool is_roof = (a + hl) / (top + hl) > roof_from * (1.0 - se) ;
        col = is_roof ? v_body.rgb : v_stem.rgb;
        n = is_roof ? vec3(0.0, 0.0, 1.0) : normalize(vec3(-u_forward.xy, 0.0));
    }
#endif
    f_colour = vec4(col * light(n, occlusion, v_axis.w) + v_haze, 1.0);
}
