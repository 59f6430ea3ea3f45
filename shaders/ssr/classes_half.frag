#version 450 core
// The half-resolution class buffer (ssr/classes.glsl): per texel t, CLASS_HALF where any pixel of its
// 2 x 2 block (2t + {0, 1}^2, inside the frame) is CLASS_HALF, else CLASS_REUSED_HALF where any is
// that (reuse over frames: the texel's history is copied, runtime/passes/ssr/reuse.py), else CLASS_NONE; the half-resolution
// trace draws against it, laid out as its fragments (sample-major within tiles: fragment f holds texel
// half_texel_of_fragment(f), ssr/half_layout.glsl).
#include "ssr/classes.glsl"
#include "ssr/half_layout.glsl"
uniform sampler2D u_classes;    // the frame's class buffer (depth, read without comparison)
uniform ivec2 u_size;           // frame (W, H)
uniform sampler2D u_half_tiles; // the tiles laid out sample-major (classes_tiles.frag)

void main()
{
    ivec2 t = half_texel_of_fragment(ivec2(gl_FragCoord.xy), u_half_tiles);
    float code = CLASS_NONE;
    for (int k = 0; k < 4; ++k) {
        ivec2 pixel = 2 * t + ivec2(k & 1, k >> 1);
        if (!all(lessThan(pixel, u_size)))
            continue;
        float pixel_code = texelFetch(u_classes, pixel, 0).r;
        if (is_class(pixel_code, CLASS_HALF))
            code = CLASS_HALF;
        else if (is_class(pixel_code, CLASS_REUSED_HALF) && code != CLASS_HALF)
            code = CLASS_REUSED_HALF;
    }
    gl_FragDepth = code;
}
