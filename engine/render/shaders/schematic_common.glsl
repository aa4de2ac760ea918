// The schematic style (the role of Lenné3D): a restrained palette close to the map colours of
// the land uses, light in three flat bands, and an aux buffer for the outline pass.
#include schematic_palette.glsl

layout(location = 0) out vec4 f_colour;
layout(location = 1) out vec4 f_aux;

vec4 pack_aux(float id, vec3 n) {
    return aux_codes(id, n, 1.0 / gl_FragCoord.w);
}
