#version 450 core
// Irregular z-buffer of a directional light, the fit: the light-space (x, y) bounds of every
// covered G-buffer point. Each invocation reduces a FIT_BLOCK x FIT_BLOCK block of pixels in
// registers, each 8 x 8 work group its 64 results in shared memory, then one atomicMin /
// atomicMax per group and bound goes into ortho_bounds (emptied by clear.comp): a work group
// covers (8 FIT_BLOCK)^2 pixels.
layout(local_size_x = 8, local_size_y = 8) in;
#include "ortho.glsl"

uniform sampler2D u_position;   // G-buffer RGBA32F: world xyz, a = covered
uniform ivec2 u_size;           // eye W, H

shared uint s_lo[2];
shared uint s_hi[2];

void main()
{
    if (gl_LocalInvocationIndex == 0u) {
        s_lo[0] = s_lo[1] = 0xFFFFFFFFu;
        s_hi[0] = s_hi[1] = 0u;
    }
    barrier();
    vec2 lo = vec2(uintBitsToFloat(0x7F800000u)), hi = -lo;
    ivec2 first = ivec2(gl_GlobalInvocationID.xy) * FIT_BLOCK;
    for (int y = first.y; y < min(first.y + FIT_BLOCK, u_size.y); ++y)
        for (int x = first.x; x < min(first.x + FIT_BLOCK, u_size.x); ++x) {
            vec4 p = texelFetch(u_position, ivec2(x, y), 0);
            if (p.a != 0.0) {
                vec2 xy = light_xy(p.xyz);
                lo = min(lo, xy);
                hi = max(hi, xy);
            }
        }
    if (lo.x <= hi.x) {
        atomicMin(s_lo[0], ordered_bits(lo.x)); atomicMin(s_lo[1], ordered_bits(lo.y));
        atomicMax(s_hi[0], ordered_bits(hi.x)); atomicMax(s_hi[1], ordered_bits(hi.y));
    }
    barrier();
    if (gl_LocalInvocationIndex == 0u && s_lo[0] != 0xFFFFFFFFu) {
        atomicMin(bounds_lo[0], s_lo[0]); atomicMin(bounds_lo[1], s_lo[1]);
        atomicMax(bounds_hi[0], s_hi[0]); atomicMax(bounds_hi[1], s_hi[1]);
    }
}
