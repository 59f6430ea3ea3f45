#version 450 core
// Wedge method, step `resolve` (one full-screen triangle): visibility from
// the centre's winding number w_c and the wedges' coverage sum C.
//   occluded = [w_c != 0] + C                                (the paper: "sum")
// With TARGETS > 0 ("union"), the per-sample winding numbers n_k = w_c + x_k
// (x_k the wedges' crossings toward sample k) correct the sum where
// silhouettes overlap:
//   occluded += mean_k [n_k > 0] - mean_k ([w_c != 0] + x_k)
// (the union of the occluders minus the sum, both estimated on the same
// samples: 0 wherever no sample is covered twice and w_c is 0 or 1, so the
// analytic sum stands exactly where it is right).
// Outputs: mask RG16F R = occluded (clamped to [0, 1]), G = strength where
// R > 0 (strength 1 for a directional light: light_distance 0); visibility
// R32F = 1 - R; background: mask 0, visibility 1.
uniform sampler2D u_position;
uniform sampler2D u_coverage;   // RG32F: R = C, G = w_c
#if TARGETS > 0
uniform sampler2D u_counts0;
#endif
#if TARGETS > 1
uniform sampler2D u_counts1;
#endif
#if TARGETS > 2
uniform sampler2D u_counts2;
#endif
uniform vec4 u_light;           // homogeneous light (common/light.glsl)
uniform float u_falloff;
#include "shadows/common/range.glsl"

#include "shadows/common/shadow_strength.glsl"
#include "common/light.glsl"

layout(location = 0) out vec2 out_mask;
layout(location = 1) out float out_visibility;

#if TARGETS > 0
// 3 signed base-256 digits (the crossings toward 3 samples) of each channel
// of an integer-valued float: adds [w_c + digit > 0] to `union_count` and
// the digits to `total`.
void decode(vec4 v, float wc, inout float union_count, inout float total)
{
    for (int c = 0; c < 4; ++c) {
        int x = int(round(v[c]));
        for (int d = 0; d < 3; ++d) {
            int digit = ((x + 128) & 255) - 128;
            x = (x - digit) / 256;
            union_count += wc + float(digit) > 0.0 ? 1.0 : 0.0;
            total += float(digit);
        }
    }
}
#endif

void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 p = texelFetch(u_position, pixel, 0);
    if (p.a == 0.0 || beyond_range(p.xyz)) {
        out_mask = vec2(0.0);
        out_visibility = 1.0;
        return;
    }
    vec2 cov = texelFetch(u_coverage, pixel, 0).rg;
    float wc = round(cov.g);
    float hard = wc != 0.0 ? 1.0 : 0.0;
    float occluded = hard + cov.r;
#if TARGETS > 0
    float union_count = 0.0, total = 0.0;
    decode(texelFetch(u_counts0, pixel, 0), wc, union_count, total);
#if TARGETS > 1
    decode(texelFetch(u_counts1, pixel, 0), wc, union_count, total);
#endif
#if TARGETS > 2
    decode(texelFetch(u_counts2, pixel, 0), wc, union_count, total);
#endif
    float k = float(SAMPLES);
    occluded += union_count / k - (hard + total / k);
#endif
    occluded = clamp(occluded, 0.0, 1.0);
    out_mask = vec2(occluded, occluded > 0.0 ? shadow_strength(light_distance(u_light, p.xyz), u_falloff) : 0.0);
    out_visibility = 1.0 - occluded;
}
