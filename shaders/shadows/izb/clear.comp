#version 450 core
// Irregular z-buffer, step 0: empty lists (head_data = 0), counters = 0, light_depth = none;
// IZB_ORTHO: the receivers' light-space bounds empty.
layout(local_size_x = 256) in;
#include "izb.glsl"
#ifdef IZB_ORTHO
#include "ortho.glsl"
#endif
uniform uint u_pixels;   // W * H

void main()
{
    uint i = gl_GlobalInvocationID.x;
    if (i < uint(CLUST))
        counters[i] = 0u;
    if (i < uint(IZB_FACES * LIGHT_RES * LIGHT_RES))
        head_data[i] = 0u;
    if (i < u_pixels)
        depth[i] = IZB_EMPTY;
#ifdef IZB_ORTHO
    if (i < 2u) {   // the empty bounds: min = +inf, max = -inf (ortho.glsl's ordered encoding)
        bounds_lo[i] = ordered_bits(uintBitsToFloat(0x7F800000u));
        bounds_hi[i] = ordered_bits(uintBitsToFloat(0xFF800000u));
    }
#endif
}
