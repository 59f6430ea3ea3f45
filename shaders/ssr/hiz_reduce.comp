#version 450 core
// Hi-Z level k from level k-1: the minimum (nearest) linear view depth of the 2x2 texels below.
// Level 0 is padded to a multiple of 2^(levels-1), so every level halves exactly and texel
// (x, y) of level k covers pixels [x 2^k, (x+1) 2^k) x [y 2^k, (y+1) 2^k).
layout(local_size_x = 8, local_size_y = 8) in;
layout(r32f, binding = 0) uniform writeonly image2D u_out;
layout(r32f, binding = 1) uniform readonly image2D u_in;
uniform ivec2 u_out_size;

void main()
{
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_out_size)))
        return;
    ivec2 q = 2 * p;
    float a = imageLoad(u_in, q).r;
    float b = imageLoad(u_in, q + ivec2(1, 0)).r;
    float c = imageLoad(u_in, q + ivec2(0, 1)).r;
    float d = imageLoad(u_in, q + ivec2(1, 1)).r;
    imageStore(u_out, p, vec4(min(min(a, b), min(c, d))));
}
