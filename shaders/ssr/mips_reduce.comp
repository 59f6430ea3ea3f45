#version 450 core
// Level k of the reflection mip chains from level k-1: a separable [1 3 3 1] / 8 blur at half
// resolution (source texels 2x-1 .. 2x+2, clamped to the edge), colour and mask together.
//   PREMULTIPLIED 1 (mask-weighted): every texel of both chains is blurred; the composite
//     divides: colour = C / M, mask = M / S, so misses weigh nothing and the result is a
//     mask-weighted average over the reflecting surface only.
//   PREMULTIPLIED 0 (the original rule): where the 2x2 block below a texel has mask 0 it is
//     copied as it is (box average, mask 0), elsewhere colour and mask are blurred as they are.
// The aux chain (surface s, ray length * m) is always blurred.
layout(local_size_x = 8, local_size_y = 8) in;
layout(rgba16f, binding = 0) uniform writeonly image2D u_colour_out;
layout(rgba16f, binding = 1) uniform writeonly image2D u_aux_out;
layout(rgba16f, binding = 2) uniform readonly image2D u_colour_in;
layout(rgba16f, binding = 3) uniform readonly image2D u_aux_in;
uniform ivec2 u_out_size;
uniform ivec2 u_in_size;

const float W[4] = float[4](0.125, 0.375, 0.375, 0.125);

void main()
{
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_out_size)))
        return;
    vec4 colour = vec4(0.0), aux = vec4(0.0), box = vec4(0.0);
    for (int j = 0; j < 4; ++j) {
        for (int i = 0; i < 4; ++i) {
            ivec2 q = clamp(2 * p + ivec2(i - 1, j - 1), ivec2(0), u_in_size - 1);
            float w = W[i] * W[j];
            vec4 c = imageLoad(u_colour_in, q);
            colour += w * c;
            aux += w * imageLoad(u_aux_in, q);
            if (i == 1 || i == 2) {
                if (j == 1 || j == 2)
                    box += 0.25 * c;
            }
        }
    }
#if !PREMULTIPLIED
    if (box.a == 0.0)
        colour = box;
#endif
    imageStore(u_colour_out, p, colour);
    imageStore(u_aux_out, p, aux);
}
