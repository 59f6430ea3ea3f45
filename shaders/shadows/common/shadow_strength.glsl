// Distance-dependent shadow strength, the G channel of every shadow mask.
// The original technique: the shadow is darker close to the light, paler far
// from it. strength(d) = falloff / (falloff + d): 1 at the light, 0.5 at
// d = falloff, -> 0 far away; smooth and monotonically decreasing.
float shadow_strength(float d, float falloff)
{
    return falloff / (falloff + d);
}
