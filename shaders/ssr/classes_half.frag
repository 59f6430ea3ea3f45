#version 450 core
// The half-resolution class buffer (ssr/classes.glsl): per texel t, CLASS_HALF where any pixel of its
// 2 x 2 block (2t + {0, 1}^2, inside the frame) is CLASS_HALF, else CLASS_NONE; the half-resolution
// trace draws against it. With QUARTER 1 the quarter-resolution one: CLASS_QUARTER where any pixel of
// the texel's 4 x 4 block (4t + {0 .. 3}^2) is CLASS_QUARTER.
#include "ssr/classes.glsl"
#ifndef QUARTER
#define QUARTER 0
#endif
#if QUARTER
const int BLOCK = 4;
const float BLOCK_CLASS = CLASS_QUARTER;
#else
const int BLOCK = 2;
const float BLOCK_CLASS = CLASS_HALF;
#endif
uniform sampler2D u_classes;    // the frame's class buffer (depth, read without comparison)
uniform ivec2 u_size;           // frame (W, H)

void main()
{
    ivec2 t = ivec2(gl_FragCoord.xy);
    float code = CLASS_NONE;
    for (int k = 0; k < BLOCK * BLOCK; ++k) {
        ivec2 pixel = BLOCK * t + ivec2(k % BLOCK, k / BLOCK);
        if (all(lessThan(pixel, u_size)) && is_class(texelFetch(u_classes, pixel, 0).r, BLOCK_CLASS))
            code = BLOCK_CLASS;
    }
    gl_FragDepth = code;
}
