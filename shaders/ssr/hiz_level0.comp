#version 450 core
// Hi-Z level 0: per pixel, the nearest linear view depth (metres along the view axis, positive
// in front) of the pixel's tangent plane over the pixel's square (docs/ssr.md, "Hi-Z"). The
// G-buffer gives the plane: the float32 world position at the pixel centre and the normal; 1/depth
// is affine in screen space on a plane, so the nearest point of the square is a corner:
//   1/z(corner) = 1/z_c + (+-gx +- gy) / 2,  g = d(1/z)/d(pixel) = dD/dpixel . n / (P . n)
// (view space: P the centre point, n the normal, D(s) the eye ray through s with D.z = -1).
// The value is clamped to [u_min_fraction z_c, z_c] (planes seen edge-on would reach the eye).
// A ray in front of this depth over a pixel is in front of the pixel's surface there, so the
// traversal may skip a cell only where no tangent plane of it can be crossed.
// Background pixels and the padding beyond the frame hold BACKGROUND_DEPTH: never hit.
#include "ssr/common.glsl"
layout(local_size_x = 8, local_size_y = 8) in;
layout(r32f, binding = 0) uniform writeonly image2D u_out;
uniform sampler2D u_position;   // RGBA32F world xyz, a = covered
uniform sampler2D u_normal;     // RGBA16F world unit normal
uniform ivec2 u_size;           // frame (W, H)
uniform ivec2 u_padded;         // level-0 size (W, H rounded up to a multiple of 2^(levels-1))
uniform mat4 u_view;            // world -> view
uniform vec2 u_ray_step;        // (2 / (W P00), 2 / (H P11)): d(eye ray D)/d(pixel) in view space
uniform float u_min_fraction;   // lower clamp, fraction of the centre depth

void main()
{
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_padded)))
        return;
    float depth = BACKGROUND_DEPTH;
    if (all(lessThan(p, u_size))) {
        vec4 position = texelFetch(u_position, p, 0);
        if (position.a > 0.5) {
            vec3 pv = (u_view * vec4(position.xyz, 1.0)).xyz;
            vec3 nv = mat3(u_view) * normalize(texelFetch(u_normal, p, 0).xyz);
            float zc = -pv.z;
            float pn = dot(pv, nv);
            float inv = 1.0 / zc;
            if (abs(pn) > 1e-12)
                inv += 0.5 * (abs(u_ray_step.x * nv.x) + abs(u_ray_step.y * nv.y)) / abs(pn);
            depth = max(1.0 / inv, u_min_fraction * zc);
        }
    }
    imageStore(u_out, p, vec4(depth));
}
