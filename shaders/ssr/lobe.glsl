// The glossy SSR's lobe, shared by the trace (one ray per pixel) and the composite's resolve
// (docs/ssr.md, "Glossy rays"). The lobe of a pixel is the split sum's: GGX half vectors about
// the mirror direction R with N = V = R, L = reflect(-R, h), restricted to L.R > 0, weighted by
// L.R, so that with every ray missing the resolve gives the prefiltered cube exactly. A ray's
// density in L is D(h) (1 + alpha^2) / 4 (h.R = h.L) and the lobe's integrand D(h) (L.R) / 4;
// the common 1/4 is left out of both. D is brdf.glsl's d_ggx.
#include "lighting/brdf.glsl"

// The resolve reuses the rays of the 4 x 4 block of pixels around each pixel: one ray each, the 16
// points of pixel_rotation().
const int RESOLVE_SAMPLES = 16;

// A fixed per-pixel point of [0, 1)^2: the 16-point Hammersley set ((i + 0.5) / 16, radical
// inverse of i) with i the pixel's place in a 4 x 4 Bayer matrix, so that every 4 x 4 block of
// pixels holds the whole set (the prefilter's own stratification) and neighbouring points differ.
vec2 pixel_sample(ivec2 pixel)
{
    const int bayer[16] = int[16](0, 8, 2, 10, 12, 4, 14, 6, 3, 11, 1, 9, 15, 7, 13, 5);
    uint i = uint(bayer[(pixel.y & 3) * 4 + (pixel.x & 3)]);
    return vec2((float(i) + 0.5) / float(RESOLVE_SAMPLES), float(bitfieldReverse(i)) * 2.3283064365386963e-10);
}

// The lobe of a pixel (unit mirror direction r, alpha) at unit direction l: D(h) (l.r), 0 where
// l.r <= 0.
float lobe_integrand(vec3 r, float alpha, vec3 l)
{
    float l_dot_r = dot(l, r);
    if (l_dot_r <= 0.0)
        return 0.0;
    vec3 h = normalize(l + r);
    return d_ggx(r, h, dot(h, r), alpha) * l_dot_r;
}
