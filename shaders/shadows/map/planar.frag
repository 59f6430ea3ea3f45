#version 450 core
// Planar shadow maps, distance pass: the value of the caster point seen through the texel
// centre (planar.geom): light-view depth (ORTHOGRAPHIC) or distance to the light, metres.
// The target (R32F array) is cleared to +inf and MIN-blended: the nearest caster wins.
#ifdef ORTHOGRAPHIC
in float g_value;
#else
in vec3 g_rel;
#endif
layout(location = 0) out float out_value;
#ifdef ALPHA_TESTED
#include "common/alpha_test.glsl"
in vec2 g_uv;           // an alpha-tested caster: cut-out points write nothing
#endif

void main()
{
#ifdef ALPHA_TESTED
    if (alpha_cut_out(g_uv))
        discard;
#endif
#ifdef ORTHOGRAPHIC
    out_value = g_value;
#else
    out_value = length(g_rel);
#endif
}
