#version 450 core
// Which tiles of the half-resolution trace are laid out sample-major (ssr/half_layout.glsl): per tile of
// HALF_TILE x HALF_TILE texels (2 HALF_TILE pixels a side), 1 where every pixel of it is inside the frame
// and CLASS_HALF or CLASS_REUSED_HALF (reuse over frames: the pixels of class HALF before the reuse decision,
// so the tiles are those of the frame without reuse; their fresh texels are whole tiles of the reuse's phase,
// 2 x 2 texels, which the layout gathers into blocks of 8 x 8 fragments: see ssr/reuse.glsl), else 0. Where a
// tile is only partly HALF (the demo's roughness-mapped floor: scattered half pixels) the texel layout keeps
// them in fewer SIMD groups.
#include "ssr/classes.glsl"
uniform sampler2D u_classes;    // the frame's class buffer (depth, read without comparison)
uniform ivec2 u_size;           // frame (W, H)
layout(location = 0) out float out_full;

void main()
{
    const int side = 2 * HALF_TILE;
    ivec2 base = ivec2(gl_FragCoord.xy) * side;
    bool full = all(lessThanEqual(base + side, u_size));
    for (int k = 0; full && k < side * side; ++k) {
        float code = texelFetch(u_classes, base + ivec2(k % side, k / side), 0).r;
        full = is_class(code, CLASS_HALF) || is_class(code, CLASS_REUSED_HALF);
    }
    out_full = full ? 1.0 : 0.0;
}
