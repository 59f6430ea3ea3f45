#version 450 core
// Shadow map, distance pass: linear distance (metres) from the light to the
// caster point seen through the texel centre. The target (R32F) is cleared
// to +inf ("no caster") and blended with MIN, so the nearest caster wins
// whatever the draw order and no depth buffer is needed.
in vec3 g_rel;
layout(location = 0) out float out_distance;

void main()
{
    out_distance = length(g_rel);
}
