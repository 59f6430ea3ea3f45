// Colour-space helpers.

// sRGB-encoded [0, 1] -> linear (exact piecewise sRGB EOTF).
vec3 srgb_to_linear(vec3 c)
{
    vec3 lo = c / 12.92;
    vec3 hi = pow((c + 0.055) / 1.055, vec3(2.4));
    return mix(lo, hi, step(vec3(0.04045), c));
}
