// The half-resolution trace's layout (runtime/passes/ssr/trace.py, HalfTrace; docs/ssr-measurements.md, "Cost"): within
// each tile of HALF_TILE x HALF_TILE texels whose pixels are all CLASS_HALF (`tiles`: 1 there,
// classes_tiles.frag) the fragments of the pass are laid out sample-major, so that neighbouring fragments
// (one SIMD group of llvmpipe's) trace rays of the same point of the 16-point set (texels 4 apart, the
// same place in their 4 x 4 blocks) rather than the 16 directions of one block: their walks diverge less.
// Per axis, fragment offset o in its tile traces texel offset 4 (o mod HALF_TILE / 4) + o / (HALF_TILE / 4).
// Fragments of the other tiles (partly HALF: scattered half pixels would spread over more SIMD groups),
// and every fragment with HALF_TILE 0, trace their own texel. The trace stores into the texel's own place
// (imageStore), so what the resolve reads is laid out as the texels; the half class buffer the trace
// draws against is laid out as its fragments (classes_half.frag).
#ifndef HALF_TILE
#define HALF_TILE 0
#endif

// The k-th pixel (k = 0 .. 3) of texel t's 2 x 2 block in the order the half trace looks for the pixel it
// traces (trace.frag's half_pixel; the reuse's copy, reuse_copy_half.frag, takes the same): a corner that
// depends on the texel's parity first, so that neighbouring texels trace pixels spread over their blocks.
ivec2 half_block_pixel(ivec2 t, int k)
{
    const ivec2 corners[4] = ivec2[4](ivec2(0, 0), ivec2(1, 1), ivec2(1, 0), ivec2(0, 1));
    int first = (t.y & 1) * 2 + (t.x & 1);
    return 2 * t + corners[(first + k) & 3];
}
ivec2 half_texel_of_fragment(ivec2 f, sampler2D tiles)
{
#if HALF_TILE > 0
    ivec2 tile = f / HALF_TILE;
    if (any(greaterThanEqual(tile, textureSize(tiles, 0))) || texelFetch(tiles, tile, 0).r < 0.5)
        return f;
    ivec2 o = f % HALF_TILE;
    return f - o + 4 * (o % (HALF_TILE / 4)) + o / (HALF_TILE / 4);
#else
    return f;
#endif
}
