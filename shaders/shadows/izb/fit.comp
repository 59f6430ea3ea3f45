#version 450 core
// Irregular z-buffer of a directional light, the fit: the light-space (x, y) bounds of every
// covered G-buffer point, reduced per 8 x 8 work group in shared memory, then by one atomicMin /
// atomicMax per group into ortho_bounds (emptied by clear.comp).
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
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    if (px.x < u_size.x && px.y < u_size.y) {
        vec4 p = texelFetch(u_position, px, 0);
        if (p.a != 0.0) {
            vec2 xy = light_xy(p.xyz);
            uvec2 o = uvec2(ordered_bits(xy.x), ordered_bits(xy.y));
            atomicMin(s_lo[0], o.x); atomicMin(s_lo[1], o.y);
            atomicMax(s_hi[0], o.x); atomicMax(s_hi[1], o.y);
        }
    }
    barrier();
    if (gl_LocalInvocationIndex == 0u && s_lo[0] != 0xFFFFFFFFu) {
        atomicMin(bounds_lo[0], s_lo[0]); atomicMin(bounds_lo[1], s_lo[1]);
        atomicMax(bounds_hi[0], s_hi[0]); atomicMax(bounds_hi[1], s_hi[1]);
    }
}
