#version 450 core
// Percentage-closer soft shadows (Fernando 2005) on the planar maps (a directional light's
// orthographic cascades, a spot's perspective map; shadows/common/planar.glsl): one full-screen
// triangle. The steps of the cube's pcss/mask.frag, per layer (blended across a cascade's band
// before its split, as the map's resolve), with the penumbra's half-width at the receiver in metres:
//   ORTHOGRAPHIC: u_light_size (tan of the disc's angular radius) x (d - d_b), d, d_b light-view
//     depths of the receiver and the blockers (the width 2 tan(a) (d - d_b));
//   perspective:  u_light_size (the sphere's radius) x (d - d_b) / d_b, d, d_b distances to the light.
// 1. Blocker search: BLOCKER_TAPS on a Vogel disk of that radius at d_b = u_search_near (the
//    nearest blocker the casters allow for), in texels of the layer.
// 2. d_b = the mean stored value of the blockers found (none: lit).
// 3-4. PCF with PCF_TAPS over the disk of the radius at d_b. Each tap is compared with the
//    receiver's biased reference minus a receiver-plane term slope_bias x tap offset x tan(theta).
// Both radii are clamped to [u_min_filter, u_max_filter] texels; the disks turn per pixel by a
// fixed 4x4 table.
//   mask       RG16F: R = shadowed fraction of the taps; G = shadow_strength(distance) where R > 0
//   visibility R32F:  1 - R; background (position alpha 0) is lit.
#include "shadows/common/planar.glsl"
#include "shadows/common/shadow_strength.glsl"
#include "shadows/common/range.glsl"

uniform sampler2D u_position;   // G-buffer RGBA32F: world xyz, a = covered
uniform sampler2D u_normal;     // G-buffer RGBA16F: world unit normal (faces the camera)
uniform float u_light_size;     // ORTHOGRAPHIC: tan(angular radius); else the light's radius (metres)
uniform float u_falloff;        // metres: strength 0.5 at this distance
uniform float u_normal_offset;  // texels (x sin theta)
uniform float u_constant_bias;  // texels
uniform float u_slope_bias;     // texels per unit tan theta (and the receiver-plane term's scale)
uniform float u_max_slope;      // clamp of tan theta
uniform float u_search_near;    // metres: nearest blocker value the search allows for
uniform float u_min_filter;     // texels
uniform float u_max_filter;     // texels

layout(location = 0) out vec2 out_mask;
layout(location = 1) out float out_visibility;

const float GOLDEN_ANGLE = 2.39996322972865332;
const float BAYER[16] = float[16](0.0, 8.0, 2.0, 10.0, 12.0, 4.0, 14.0, 6.0,
                                  3.0, 11.0, 1.0, 9.0, 15.0, 7.0, 13.0, 5.0);

vec2 vogel(int i, int n, float turn)
{
    float rad = sqrt((float(i) + 0.5) / float(n));
    float ang = float(i) * GOLDEN_ANGLE + turn;
    return rad * vec2(cos(ang), sin(ang));
}

// Half-width (metres, at the receiver) of the penumbra of blockers at value b for a receiver at d.
float half_width(float d, float b)
{
#ifdef ORTHOGRAPHIC
    return u_light_size * max(d - b, 0.0);
#else
    return u_light_size * max(d - b, 0.0) / max(b, 1e-6);
#endif
}

float pcss(int k, vec3 p, vec3 n, float sin_t, float tan_t, float turn)
{
    vec3 q = p + n * (u_normal_offset * planar_texel(k, planar_value(p)) * sin_t);
    float d = planar_value(q);
    float texel = planar_texel(k, d);
    float reference = d - texel * (u_constant_bias + u_slope_bias * tan_t);
    float plane = u_slope_bias * texel * tan_t;  // metres of receiver-plane clearance per texel of offset
    vec2 uv = planar_uv(k, q);

    float near = min(u_search_near, d - 1e-4 * abs(d) - 1e-6);
    float search = clamp(half_width(d, near) / texel, u_min_filter, u_max_filter);
    float blockers = 0.0;
    int found = 0;
    for (int i = 0; i < BLOCKER_TAPS; ++i) {
        vec2 o = search * vogel(i, BLOCKER_TAPS, turn);
        float s = planar_stored(k, uv, o);
        if (s < reference - plane * length(o)) {
            blockers += s;
            ++found;
        }
    }
    if (found == 0)
        return 0.0;
    float d_b = blockers / float(found);
    float width = clamp(half_width(d, d_b) / texel, u_min_filter, u_max_filter);
    int shadowed = 0;
    for (int i = 0; i < PCF_TAPS; ++i) {
        vec2 o = width * vogel(i, PCF_TAPS, turn);
        if (planar_stored(k, uv, o) < reference - plane * length(o))
            ++shadowed;
    }
    return float(shadowed) / float(PCF_TAPS);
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
    vec3 l = normalize(toward_light(u_light, p.xyz));
    float cos_t = clamp(dot(n, l), -1.0, 1.0);
    float sin_t = sqrt(max(1.0 - cos_t * cos_t, 0.0));
    float tan_t = cos_t > 0.0 ? min(sin_t / max(cos_t, 1e-6), u_max_slope) : 0.0;
    float turn = 6.28318530718 * BAYER[(pixel.y & 3) * 4 + (pixel.x & 3)] / 16.0;
    int k0, k1;
    float w;
    planar_layers(p.xyz, k0, k1, w);
    float shadow = pcss(k0, p.xyz, n, sin_t, tan_t, turn);
    if (k1 != k0)
        shadow = mix(shadow, pcss(k1, p.xyz, n, sin_t, tan_t, turn), w);
    out_mask = vec2(shadow, shadow > 0.0 ? shadow_strength(light_distance(u_light, p.xyz), u_falloff) : 0.0);
    out_visibility = 1.0 - shadow;
}
