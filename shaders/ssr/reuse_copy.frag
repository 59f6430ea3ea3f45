#version 450 core
// Reuse over frames (runtime/passes/ssr/reuse.py): a reused pixel's full-resolution trace targets from the
// history at the texel reuse_source() gives (ssr/reuse.glsl; the level-0 pass found it valid there), so
// that its neighbours' resolves and the mip chain read them as if it had traced. Drawn over the reused
// pixels of the classes with full-resolution targets (depth test LESS at CLASS_REUSED_HALF: the reused
// half-resolution pixels have none) into the trace's framebuffer.
#include "ssr/reuse.glsl"
#ifndef LOBE
#define LOBE 1
#endif
uniform sampler2D u_position;       // RGBA32F world xyz
uniform sampler2D u_prev_ssr;       // the history of ssr, ssr_hit, ray (u_prev_ray_length, ssr/reuse.glsl)
uniform sampler2D u_prev_hit;       // (and sample_ray, sample_value)
uniform vec3 u_eye;                 // world eye (metres)
#if LOBE
uniform sampler2D u_prev_sample_ray;
uniform sampler2D u_prev_sample_value;
#endif
layout(location = 0) out vec4 out_ssr;
layout(location = 1) out vec4 out_hit;
layout(location = 2) out float out_ray;
#if LOBE
layout(location = 3) out vec4 out_sample_ray;
layout(location = 4) out vec4 out_sample_value;
#endif

void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    ivec2 q;
    reuse_source(texelFetch(u_position, pixel, 0).xyz, u_eye, reuse_follow(pixel), vec2(textureSize(u_position, 0)),
                 q);
    out_ssr = texelFetch(u_prev_ssr, q, 0);
    out_hit = texelFetch(u_prev_hit, q, 0);
    out_ray = texelFetch(u_prev_ray_length, q, 0).r;
#if LOBE
    out_sample_ray = texelFetch(u_prev_sample_ray, q, 0);
    out_sample_value = texelFetch(u_prev_sample_value, q, 0);
#endif
}
