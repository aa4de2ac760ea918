// Colours of trees and buildings in the realistic style; tint (0..1) varies each instance.

vec3 crown_colour(float kind, float tint) {
    vec3 col;
    if (kind == 0.0) col = mix(vec3(0.09, 0.18, 0.08), vec3(0.16, 0.26, 0.12), tint);        // spruce, pine
    else if (kind == 1.0) col = mix(vec3(0.20, 0.33, 0.11), vec3(0.34, 0.43, 0.16), tint);   // beech, oak
    else if (kind == 2.0) col = mix(vec3(0.24, 0.31, 0.13), vec3(0.35, 0.36, 0.18), tint);   // bushes
    else col = mix(vec3(0.22, 0.37, 0.13), vec3(0.36, 0.42, 0.24), tint);                    // fruit, olive
    float wobble = fract(tint * 7.13);
    return col * (0.88 + 0.24 * wobble);
}

const vec3 TRUNK = vec3(0.26, 0.20, 0.14);

vec3 wall_colour(float kind, float tint) {
    if (kind == 6.0) return mix(vec3(0.86, 0.80, 0.66), vec3(0.92, 0.88, 0.78), tint);        // limestone
    int i = int(tint * 4.0);
    return i == 0 ? vec3(0.86, 0.82, 0.72) : i == 1 ? vec3(0.90, 0.89, 0.86)
         : i == 2 ? vec3(0.82, 0.70, 0.52) : vec3(0.74, 0.73, 0.71);
}

vec3 roof_colour(float kind, float tint) {
    if (kind == 5.0) return vec3(0.52, 0.49, 0.46) + 0.08 * tint;                           // flat roofs
    if (kind == 6.0) return mix(vec3(0.80, 0.76, 0.66), vec3(0.88, 0.85, 0.78), tint);        // stone terraces
    float t = fract(tint * 3.7);                      // mostly clay tiles, some brown, some slate
    return t < 0.55 ? mix(vec3(0.66, 0.27, 0.16), vec3(0.58, 0.24, 0.15), t / 0.55)
         : t < 0.8 ? vec3(0.46, 0.25, 0.17) : vec3(0.30, 0.30, 0.33);
}
