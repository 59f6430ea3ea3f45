// The half-resolution resolve's window (docs/ssr.md, "Half-resolution lobe rays"): a HALF pixel resolves
// the rays of the 4 x 4 half-resolution texels nearest its centre, from texel half_window(pixel) on
// (on each axis texels -2 .. 1 from its block's on an even pixel, -1 .. 2 on an odd one: each point of
// the sample set once). half_window_hit(): whether any ray of that window hit something, from the hit
// mask (R16F, 1 where a texel's ray hit) at mip 2, read bilinearly at the window's centre, which
// covers the window's 4 x 4 texels (and, bilinear, at most their 8 x 8 neighbourhood: conservative).
// Shared by the composite's resolve and the pass that splits the HALF pixels by it (classes_no_hit.frag).
ivec2 half_window(ivec2 pixel)
{
    return (pixel >> 1) - 2 + (pixel & 1);
}

bool half_window_hit(sampler2D hits, ivec2 lo)
{
    return textureLod(hits, (vec2(lo) + 2.0) / vec2(textureSize(hits, 0)), 2.0).r > 0.0;
}

// The half-resolution trace's layout (runtime/passes/ssr/trace.py, HalfTrace): the fragments of the pass
// are laid out sample-major, so that neighbouring fragments (one SIMD group of llvmpipe's) trace rays of
// the same point of the 16-point set (texels 4 apart, the same place in their 4 x 4 blocks) rather than
// the 16 different directions of one block: their walks diverge less. Fragment f of a target of
// `size` (multiples of 4; quarter q = size / 4) traces texel 4 (f mod q) + f / q; the trace writes the
// texel's own place (imageStore), so what the resolve reads is laid out as before.
// (SAMPLE_MAJOR 0: fragment f traces texel f, the layout before, kept for comparison.)
#ifndef SAMPLE_MAJOR
#define SAMPLE_MAJOR 1
#endif
ivec2 half_texel_of_fragment(ivec2 f, ivec2 size)
{
#if SAMPLE_MAJOR
    ivec2 q = size >> 2;
    return 4 * (f % q) + f / q;
#else
    return f;
#endif
}
