#version 450 core
// Hi-Z level 0: linear view depth (metres along the view axis, positive in front) of every
// pixel, from the G-buffer's world positions (float32, exact; the 24-bit window depth is not
// used). Background pixels and the padding beyond the frame hold BACKGROUND_DEPTH: no ray is
// ever behind them, so the background cannot be hit.
#include "ssr/common.glsl"
layout(local_size_x = 8, local_size_y = 8) in;
layout(r32f, binding = 0) uniform writeonly image2D u_out;
uniform sampler2D u_position;   // RGBA32F world xyz, a = covered
uniform ivec2 u_size;           // frame (W, H)
uniform ivec2 u_padded;         // level-0 size (W, H rounded up to a multiple of 2^(levels-1))
uniform vec4 u_view_row2;       // row 2 of the world->view matrix: depth = -(row.xyz . p + row.w)

void main()
{
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_padded)))
        return;
    float depth = BACKGROUND_DEPTH;
    if (all(lessThan(p, u_size))) {
        vec4 position = texelFetch(u_position, p, 0);
        if (position.a > 0.5)
            depth = -(dot(u_view_row2.xyz, position.xyz) + u_view_row2.w);
    }
    imageStore(u_out, p, vec4(depth));
}
