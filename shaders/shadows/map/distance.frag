#version 450 core
// Shadow map, distance pass: linear distance (metres) from the light to the
// caster point seen through the texel centre. The target (R32F) is cleared
// to +inf ("no caster") and blended with MIN, so the nearest caster wins
// whatever the draw order and no depth buffer is needed.
// ALPHA_TESTED: an alpha-tested caster; its cut-out points write nothing (light passes).
in vec3 g_rel;
layout(location = 0) out float out_distance;
#ifdef ALPHA_TESTED
#include "common/alpha_test.glsl"
in vec2 g_uv;
#endif

void main()
{
#ifdef ALPHA_TESTED
    if (alpha_cut_out(g_uv))
        discard;
#endif
    out_distance = length(g_rel);
}
