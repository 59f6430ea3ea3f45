#version 450 core
// Percentage-closer soft shadows (Fernando 2005) from the distance cube of
// the shadow-map baseline (common/cube.glsl): one full-screen triangle.
// See runtime/passes/shadows/pcss.py for the formulas and defaults.
//   mask       RG16F: R = shadowed fraction of the filter taps (0 lit .. 1
//              umbra); G = shadow_strength(distance to the light) where R > 0, else 0
//   visibility R32F:  1 - R; background (position alpha 0) is lit.
//
// Defines from the pass: BLOCKER_TAPS, PCF_TAPS.
// Angles are measured from the light's centre; on a cube face a tap
// offset of o texels is the direction r + (U o.x + V o.y) ma (2 / R).
// 1. Blocker search: BLOCKER_TAPS on a Vogel disk of angular radius
//    r_light (d - d_n) / (d d_n) (the cone from the receiver to the light at
//    the nearest possible blocker distance d_n = u_search_near).
// 2. d_b = the mean distance of the blockers found (none: lit).
// 3. Filter radius r_light (d - d_b) / (d d_b): the cone at the blockers.
// 4. PCF with PCF_TAPS over that disk. Each tap is compared with the
//    receiver's distance minus the slope-scaled bias of the shadow map plus
//    a receiver-plane term, slope_bias x (tap offset in metres) x tan(theta),
//    so wide filters on tilted receivers do not shadow themselves.
// Both disks are turned per pixel by a fixed 4x4 interleaved table (stable frames).
#include "shadows/common/cube.glsl"
#include "shadows/common/shadow_strength.glsl"
#include "shadows/common/range.glsl"

uniform sampler2DArray u_cube;  // R32F (R, R, 6): distance light -> nearest caster, +inf = none
uniform sampler2D u_position;   // G-buffer RGBA32F: world xyz, a = covered
uniform sampler2D u_normal;     // G-buffer RGBA16F: world unit normal (faces the camera)
uniform vec3 u_light;           // light centre, world metres
uniform float u_radius;         // light sphere radius, metres
uniform float u_falloff;        // metres: strength 0.5 at this distance
uniform float u_resolution;     // R, texels per face edge
uniform float u_normal_offset;  // texels (x sin theta)
uniform float u_constant_bias;  // texels
uniform float u_slope_bias;     // texels per unit tan theta (and the receiver-plane term's scale)
uniform float u_max_slope;      // clamp of tan theta
uniform float u_search_near;    // metres: nearest blocker distance the search allows for
uniform float u_min_filter;     // texels: the smallest filter radius (the hard edge's PCF)
uniform float u_max_filter;     // texels: the largest search and filter radius

layout(location = 0) out vec2 out_mask;
layout(location = 1) out float out_visibility;

const float GOLDEN_ANGLE = 2.39996322972865332;
const float BAYER[16] = float[16](0.0, 8.0, 2.0, 10.0, 12.0, 4.0, 14.0, 6.0,
                                  3.0, 11.0, 1.0, 9.0, 15.0, 7.0, 13.0, 5.0);

float stored_distance(vec3 r)
{
    return texelFetch(u_cube, cube_texel(r, u_resolution), 0).r;
}

vec2 vogel(int i, int n, float turn)
{
    float rad = sqrt((float(i) + 0.5) / float(n));
    float ang = float(i) * GOLDEN_ANGLE + turn;
    return rad * vec2(cos(ang), sin(ang));
}

void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 p = texelFetch(u_position, pixel, 0);
    if (p.a == 0.0 || beyond_range(p.xyz)) {
        out_mask = vec2(0.0);
        out_visibility = 1.0;
        return;
    }
    vec3 n = normalize(texelFetch(u_normal, pixel, 0).xyz);
    vec3 to_light = u_light - p.xyz;
    float d0 = length(to_light);
    float cos_t = clamp(dot(n, to_light / max(d0, 1e-30)), -1.0, 1.0);
    float sin_t = sqrt(max(1.0 - cos_t * cos_t, 0.0));
    float tan_t = cos_t > 0.0 ? min(sin_t / max(cos_t, 1e-6), u_max_slope) : 0.0;
    float texel = 2.0 / u_resolution;  // radians per texel at a face centre

    vec3 q = p.xyz + n * (u_normal_offset * texel * d0 * sin_t);
    vec3 r = q - u_light;
    float d = length(r);
    float reference = d - texel * d * (u_constant_bias + u_slope_bias * tan_t);
    int f = cube_face(r);
    float ma = dot(r, FACE_A[f]);
    vec3 du = FACE_U[f] * (ma * texel);
    vec3 dv = FACE_V[f] * (ma * texel);
    float plane = u_slope_bias * ma * texel * tan_t;  // metres of receiver-plane clearance per texel of offset
    float turn = 6.28318530718 * BAYER[(pixel.y & 3) * 4 + (pixel.x & 3)] / 16.0;

    // 1-2. Blocker search.
    float d_n = min(u_search_near, 0.999 * d);
    float search = clamp(u_radius * (d - d_n) / (d * d_n) / texel, u_min_filter, u_max_filter);
    float blockers = 0.0;
    int found = 0;
    for (int i = 0; i < BLOCKER_TAPS; ++i) {
        vec2 o = search * vogel(i, BLOCKER_TAPS, turn);
        float s = stored_distance(r + du * o.x + dv * o.y);
        if (s < reference - plane * length(o)) {
            blockers += s;
            ++found;
        }
    }
    float shadow = 0.0;
    if (found > 0) {
        // 3-4. Penumbra estimate and the variable filter.
        float d_b = blockers / float(found);
        float width = clamp(u_radius * (d - d_b) / (d * d_b) / texel, u_min_filter, u_max_filter);
        int shadowed = 0;
        for (int i = 0; i < PCF_TAPS; ++i) {
            vec2 o = width * vogel(i, PCF_TAPS, turn);
            if (stored_distance(r + du * o.x + dv * o.y) < reference - plane * length(o))
                ++shadowed;
        }
        shadow = float(shadowed) / float(PCF_TAPS);
    }
    out_mask = vec2(shadow, shadow > 0.0 ? shadow_strength(d0, u_falloff) : 0.0);
    out_visibility = 1.0 - shadow;
}
