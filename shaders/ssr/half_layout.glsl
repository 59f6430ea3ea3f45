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
