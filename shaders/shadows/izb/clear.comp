#version 450 core
// Irregular z-buffer, step 0: empty lists (head_data = 0), counters = 0, light_depth = none.
layout(local_size_x = 256) in;
#include "izb.glsl"
uniform uint u_pixels;   // W * H

void main()
{
    uint i = gl_GlobalInvocationID.x;
    if (i < uint(CLUST))
        counters[i] = 0u;
    if (i < uint(6 * LIGHT_RES * LIGHT_RES))
        head_data[i] = 0u;
    if (i < u_pixels)
        depth[i] = IZB_EMPTY;
}
