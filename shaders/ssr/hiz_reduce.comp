#version 450 core
// Hi-Z level k from level k-1: the nearest (min, r) and farthest (max, g) linear view depth of the
// 2x2 texels below.
// Level 0 is padded to a multiple of 2^(levels-1), so every level halves exactly and texel
// (x, y) of level k covers pixels [x 2^k, (x+1) 2^k) x [y 2^k, (y+1) 2^k).
layout(local_size_x = 8, local_size_y = 8) in;
layout(rg32f, binding = 0) uniform writeonly image2D u_out;
layout(rg32f, binding = 1) uniform readonly image2D u_in;
uniform ivec2 u_out_size;

void main()
{
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_out_size)))
        return;
    ivec2 q = 2 * p;
    vec2 a = imageLoad(u_in, q).rg;
    vec2 b = imageLoad(u_in, q + ivec2(1, 0)).rg;
    vec2 c = imageLoad(u_in, q + ivec2(0, 1)).rg;
    vec2 d = imageLoad(u_in, q + ivec2(1, 1)).rg;
    imageStore(u_out, p, vec4(min(min(a.x, b.x), min(c.x, d.x)), max(max(a.y, b.y), max(c.y, d.y)), 0.0, 0.0));
}
