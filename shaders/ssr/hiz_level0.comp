#version 450 core
// Hi-Z level 0: per pixel, the nearest linear view depth (metres along the view axis, positive
// in front) of the pixel's tangent plane over the pixel's square (docs/ssr.md, "Hi-Z"). The
// G-buffer gives the plane: the float32 world position at the pixel centre and the normal; 1/depth
// is affine in screen space on a plane, so the nearest point of the square is a corner:
//   1/z(corner) = 1/z_c + (+-gx +- gy) / 2,  g = d(1/z)/d(pixel) = dD/dpixel . n / (P . n)
// (view space: P the centre point, n the normal, D(s) the eye ray through s with D.z = -1).
// The value is clamped to [u_min_fraction z_c, z_c] (planes seen edge-on would reach the eye).
// Channel g: the farthest depth the pixel's surface may occupy: the farthest depth of the plane over
// the square (the opposite corner, clamped to [z_c, z_c / u_min_fraction]) and, behind it, the
// object's back where the second depth layer has one (u_back > z_c), else u_thickness more; 0 on the
// background. A ray behind it over a cell passes behind every surface there.
// A ray in front of this depth over a pixel is in front of the pixel's surface there, so the
// traversal may skip a cell only where no tangent plane of it can be crossed.
// Background pixels and the padding beyond the frame hold BACKGROUND_DEPTH: never hit.
//
// Also, per frame pixel, the normal curvature of its surface along x and y (1/m, > 0 convex; 0 where
// no neighbour on that axis shows the same surface) into u_curvature: the mean over the two
// neighbours e on the axis that lie within two pixel footprints of the pixel's tangent plane with
// normals within acos(u_same_normal_cos) of its own of dot(n_e - n, p_e - p) / |p_e - p|^2.
#include "ssr/common.glsl"
layout(local_size_x = 8, local_size_y = 8) in;
layout(rg32f, binding = 0) uniform writeonly image2D u_out;
layout(rg32f, binding = 1) uniform writeonly image2D u_curvature;
uniform sampler2D u_position;   // RGBA32F world xyz, a = covered
uniform sampler2D u_normal;     // RGBA16F world unit normal
uniform ivec2 u_size;           // frame (W, H)
uniform ivec2 u_padded;         // level-0 size (W, H rounded up to a multiple of 2^(levels-1))
uniform mat4 u_view;            // world -> view
uniform vec2 u_ray_step;        // (2 / (W P00), 2 / (H P11)): d(eye ray D)/d(pixel) in view space
uniform float u_min_fraction;   // lower clamp, fraction of the centre depth
uniform float u_focal_px;       // focal length in pixels (a pixel's footprint = depth / u_focal_px)
uniform float u_same_normal_cos;
uniform sampler2D u_back;       // R32F linear view depth of the second depth layer (0: nothing behind)
uniform int u_has_back;         // 0: no second layer, every surface is u_thickness thick
uniform float u_thickness;      // metres a surface extends behind itself where no back is known

float axis_curvature(ivec2 p, ivec2 step, vec3 pw, vec3 n, float footprint)
{
    float sum = 0.0, count = 0.0;
    for (int k = 0; k < 2; ++k) {
        ivec2 e = k == 0 ? p + step : p - step;
        if (any(lessThan(e, ivec2(0))) || any(greaterThanEqual(e, u_size)))
            continue;
        vec4 p_e = texelFetch(u_position, e, 0);
        vec3 d = p_e.xyz - pw;
        if (p_e.a < 0.5 || abs(dot(d, n)) > 2.0 * footprint)
            continue;
        vec3 n_e = normalize(texelFetch(u_normal, e, 0).xyz);
        if (dot(n_e, n) < u_same_normal_cos)
            continue;
        sum += dot(n_e - n, d) / max(dot(d, d), 1e-12);
        count += 1.0;
    }
    return count > 0.0 ? sum / count : 0.0;
}

void main()
{
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_padded)))
        return;
    float depth = BACKGROUND_DEPTH;
    float far = 0.0;                // background: nothing to pass behind
    if (all(lessThan(p, u_size))) {
        vec4 position = texelFetch(u_position, p, 0);
        vec2 curvature = vec2(0.0);
        if (position.a > 0.5) {
            vec3 n = normalize(texelFetch(u_normal, p, 0).xyz);
            vec3 pv = (u_view * vec4(position.xyz, 1.0)).xyz;
            vec3 nv = mat3(u_view) * n;
            float zc = -pv.z;
            float pn = dot(pv, nv);
            float spread = abs(pn) > 1e-12
                ? 0.5 * (abs(u_ray_step.x * nv.x) + abs(u_ray_step.y * nv.y)) / abs(pn) : 0.0;
            depth = max(1.0 / (1.0 / zc + spread), u_min_fraction * zc);
            float inv_far = 1.0 / zc - spread;
            far = inv_far > 1.0 / (zc / u_min_fraction) ? 1.0 / inv_far : zc / u_min_fraction;
            float back = u_has_back != 0 ? texelFetch(u_back, p, 0).r : 0.0;
            far = back > zc ? max(far, back) : far + u_thickness;
            float footprint = zc / u_focal_px;
            curvature = vec2(axis_curvature(p, ivec2(1, 0), position.xyz, n, footprint),
                             axis_curvature(p, ivec2(0, 1), position.xyz, n, footprint));
        }
        imageStore(u_curvature, p, vec4(curvature, 0.0, 0.0));
    }
    imageStore(u_out, p, vec4(depth, far, 0.0, 0.0));
}
