#version 450 core
// Reuse over frames (runtime/passes/ssr/reuse.py): a reused half-resolution texel's targets (key, ray,
// value, hits) from the history at the texel that the first reused pixel of its 2 x 2 block (in the
// half trace's order, trace.frag's half_pixel) reprojects into (ssr/reuse.glsl), stored at the texel's
// own place. Drawn over the half class buffer's reused texels (CLASS_REUSED_HALF, depth test
// EQUAL), laid out as the half trace's fragments (ssr/half_layout.glsl).
#include "ssr/classes.glsl"
#include "ssr/half_layout.glsl"
#include "ssr/reuse.glsl"
layout(early_fragment_tests) in;    // image stores: only the texels that pass the class test
layout(rgba32ui, binding = 0) uniform writeonly uimage2D u_key_image;
layout(rgba32f, binding = 1) uniform writeonly image2D u_ray_image;
layout(rgba32f, binding = 2) uniform writeonly image2D u_value_image;
layout(r16f, binding = 3) uniform writeonly image2D u_hits_image;
uniform sampler2D u_position;       // RGBA32F world xyz (frame size)
uniform sampler2D u_classes;        // the frame's class buffer
uniform sampler2D u_half_tiles;     // the tiles laid out sample-major (classes_tiles.frag)
uniform usampler2D u_prev_key;      // the history of the half-resolution targets
uniform sampler2D u_prev_ray;
uniform sampler2D u_prev_value;
uniform sampler2D u_prev_hits;

void main()
{
    ivec2 t = half_texel_of_fragment(ivec2(gl_FragCoord.xy), u_half_tiles);
    ivec2 size = textureSize(u_position, 0);
    ivec2 q = ivec2(0);
    for (int k = 0; k < 4; ++k) {
        ivec2 pixel = half_block_pixel(t, k);
        if (all(lessThan(pixel, size)) && is_class(texelFetch(u_classes, pixel, 0).r, CLASS_REUSED_HALF)) {
            reproject(texelFetch(u_position, pixel, 0).xyz, vec2(size), q);
            break;
        }
    }
    q >>= 1;
    imageStore(u_key_image, t, texelFetch(u_prev_key, q, 0));
    imageStore(u_ray_image, t, texelFetch(u_prev_ray, q, 0));
    imageStore(u_value_image, t, texelFetch(u_prev_value, q, 0));
    imageStore(u_hits_image, t, vec4(texelFetch(u_prev_hits, q, 0).r));
}
