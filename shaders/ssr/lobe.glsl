// The glossy SSR's lobe, shared by the trace (one ray per pixel) and the composite's resolve
// (docs/ssr.md, "Glossy rays"). The lobe of a pixel is the split sum's: GGX half vectors about
// the mirror direction R with N = V = R, L = reflect(-R, h), restricted to L.R > 0, weighted by
// L.R, so that with every ray missing the resolve gives the prefiltered cube exactly. A ray's
// density in L is D(h) (1 + alpha^2) / 4 (h.R = h.L) and the lobe's integrand D(h) (L.R) / 4;
// the common 1/4 is left out of both. D is brdf.glsl's d_ggx. The part of the lobe under the
// receiver's horizon is the split sum's cube's (no ray leaves the surface into it):
// lobe_below_horizon() gives its share, so that the resolve estimates the rest from the rays above.
#include "lighting/brdf.glsl"

// The resolve reuses the rays of the 4 x 4 block of pixels around each pixel: one ray each, the 16
// points of pixel_sample().
const int RESOLVE_SAMPLES = 16;

// A fixed per-pixel point of [0, 1)^2: the 16-point Hammersley set ((i + 0.5) / 16, radical
// inverse of i) with i the pixel's place in a 4 x 4 Bayer matrix, so that every 4 x 4 block of
// pixels holds the whole set (the prefilter's own stratification) and neighbouring points differ.
vec2 hammersley16(uint i)
{
    return vec2((float(i) + 0.5) / float(RESOLVE_SAMPLES), float(bitfieldReverse(i)) * 2.3283064365386963e-10);
}

uint bayer_index(ivec2 pixel)
{
    const int bayer[16] = int[16](0, 8, 2, 10, 12, 4, 14, 6, 3, 11, 1, 9, 15, 7, 13, 5);
    return uint(bayer[(pixel.y & 3) * 4 + (pixel.x & 3)]);
}

vec2 pixel_sample(ivec2 pixel)
{
    return hammersley16(bayer_index(pixel));
}

// The k-th point of a pixel that traces several lobe rays (class MULTI, runtime/passes/ssr/multi.py): the
// set's point i XOR the k-th element of the group spanned by 11, 10, 4, 2 (k's bits pick them), i the
// pixel's Bayer index, so that k = 0 is pixel_sample()'s point and a pixel's first 2, 4, 8 points are
// stratified (2: opposite quadrants of [0, 1)^2; 4: one a quadrant; 8: one in each quarter of x times half
// of y; 16: the whole set); with 4, the four pixels of a 2 x 2 block share no point (every element but 0
// changes the index's two low bits, which the Bayer matrix keeps within the block).
vec2 pixel_sample_k(ivec2 pixel, int k)
{
    const uint generators[4] = uint[4](11u, 10u, 4u, 2u);
    uint i = bayer_index(pixel);
    for (int b = 0; b < 4; ++b)
        if ((k & (1 << b)) != 0)
            i ^= generators[b];
    return hammersley16(i);
}

// The weight of a ray reused at a pixel whose lobe is about unit r with alpha, the ray's direction from
// the pixel the unit l, its own density `density` (its pixel's lobe, along its own direction): the
// pixel's lobe at l, D(h) (l.r), over the defensive mixture (density + the pixel's own density at l) / 2,
// 0 where l.r <= 0. The plain ratio D(h) (l.r) / density lets a ray from a neighbour whose lobe is
// turned away (a curved surface, another roughness) weigh without bound where its own lobe is thin and
// the pixel's is not; the mixture bounds it by 2 (l.r) / (1 + alpha^2) and leaves rays of the pixel's
// own lobe their weight. The full mixture of the block's 16 lobes (balance heuristic) was measured
// too: a little more accurate, 40-60 % more resolve time (docs/ssr-measurements.md).
float reuse_weight(vec3 r, float alpha, vec3 l, float density)
{
    float l_dot_r = dot(l, r);
    if (l_dot_r <= 0.0)
        return 0.0;
    vec3 h = normalize(l + r);
    float d = d_ggx(r, h, dot(h, r), alpha);
    return d * l_dot_r / (0.5 * (density + d * (1.0 + alpha * alpha)));
}

// A ray (hit point, density) or (direction, -density) reused at a pixel (the resolves, composite.frag; the multi pass's own rays, trace.frag) (unit normal n, lobe axis r,
// alpha), the direction of a hit taken from `from` (the pixel's own point, or the ray's origin): its
// weight, 0 under the pixel's horizon (the cube's share), and whether it hit.
float tap_weight(vec3 from, vec3 n, vec3 r, float alpha, vec4 ray, out bool hit)
{
    hit = ray.w > 0.0;
    vec3 l = hit ? normalize(ray.xyz - from) : ray.xyz;
    if (dot(l, n) <= 0.0)
        return 0.0;
    return reuse_weight(r, alpha, l, abs(ray.w));
}

// The share of the lobe (unit axis r, alpha; weighted by L.r as the prefilter, restricted to L.r > 0)
// under the plane of unit normal n (L.n <= 0): the midpoint rule over HORIZON_STRATA strata of the
// sampling's first coordinate u (pixel_sample's x). The directions of one u lie on a cone of half-angle
// gamma = 2 theta_h about r, weighted cos(gamma); with beta the elevation of r above the plane, the
// share acos(tan(beta) / tan(gamma)) / pi of that cone lies under it (none when gamma <= beta).
// Against a 4096-sample count of the glossy reference's lobe (tests/test_ssr_glossy.py): within 0.012
// (mean 0.003; 16 strata: 0.005, the same reflection to 0.1 point and 5-10 % more composite time).
const int HORIZON_STRATA = 8;

float lobe_below_horizon(vec3 r, vec3 n, float alpha)
{
    float sin_beta = clamp(dot(r, n), -1.0, 1.0);
    float cos_beta = sqrt(1.0 - sin_beta * sin_beta);
    float a2 = alpha * alpha;
    float below = 0.0, total = 0.0;
    for (int k = HORIZON_STRATA - 1; k >= 0; --k) {  // the widest cone first: none under, none narrower
        float u = (float(k) + 0.5) / (float(HORIZON_STRATA) * (1.0 + a2));
        float cos_gamma = 2.0 * (1.0 - u) / (1.0 + (a2 - 1.0) * u) - 1.0;  // cos(2 theta_h) > 0
        float sin_gamma = sqrt(max(1.0 - cos_gamma * cos_gamma, 0.0));
        total += cos_gamma;
        if (sin_beta * cos_gamma < cos_beta * sin_gamma)  // tan(beta) / tan(gamma) < 1: under the plane too
            below += cos_gamma * acos(max(sin_beta * cos_gamma / (cos_beta * sin_gamma), -1.0));
        else if (below == 0.0)
            return 0.0;
    }
    return below / (PI * total);
}
