#version 450 core
// Shadow map resolve on the planar maps (a directional light's orthographic cascades, a spot's
// perspective map; shadows/common/planar.glsl): one full-screen triangle; per G-buffer point,
// PCF in the layer(s) it falls in, blended across a cascade's band before its split
// (runtime/passes/shadows/planar.py). Normal offset, bias and the PCF radius are in texels of
// the layer, as in the cube's mask.frag:
//   q = p + n u_normal_offset texel sin t;  reference = value(q) - texel (constant + slope tan t);
//   a tap (Vogel disk of radius u_pcf_radius texels, PCF_TAPS taps) is in shadow when its
//   stored value < reference.
//   mask       RG16F: R = shadowed fraction of the taps; G = shadow_strength(distance) where R > 0
//              (1 for a directional light), else 0
//   visibility R32F:  1 - R; background (position alpha 0) is lit.
#include "shadows/common/planar.glsl"
#include "shadows/common/shadow_strength.glsl"
#include "shadows/common/range.glsl"

uniform sampler2D u_position;   // G-buffer RGBA32F: world xyz, a = covered
uniform sampler2D u_normal;     // G-buffer RGBA16F: world unit normal (faces the camera)
uniform float u_falloff;        // metres: strength 0.5 at this distance
uniform float u_pcf_radius;     // texels
uniform float u_normal_offset;  // texels (x sin theta)
uniform float u_constant_bias;  // texels
uniform float u_slope_bias;     // texels per unit tan theta
uniform float u_max_slope;      // clamp of tan theta

layout(location = 0) out vec2 out_mask;
layout(location = 1) out float out_visibility;

const float GOLDEN_ANGLE = 2.39996322972865332;

float pcf(int k, vec3 p, vec3 n, float sin_t, float tan_t)
{
    vec3 q = p + n * (u_normal_offset * planar_texel(k, planar_value(p)) * sin_t);
    float d = planar_value(q);
    float reference = d - planar_texel(k, d) * (u_constant_bias + u_slope_bias * tan_t);
    vec2 uv = planar_uv(k, q);
    int shadowed = 0;
    for (int i = 0; i < PCF_TAPS; ++i) {
        float rad = u_pcf_radius * sqrt((float(i) + 0.5) / float(PCF_TAPS));
        float ang = float(i) * GOLDEN_ANGLE;
        if (planar_stored(k, uv, rad * vec2(cos(ang), sin(ang))) < reference)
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
    int k0, k1;
    float w;
    planar_layers(p.xyz, k0, k1, w);
    float shadow = pcf(k0, p.xyz, n, sin_t, tan_t);
    if (k1 != k0)
        shadow = mix(shadow, pcf(k1, p.xyz, n, sin_t, tan_t), w);
    out_mask = vec2(shadow, shadow > 0.0 ? shadow_strength(light_distance(u_light, p.xyz), u_falloff) : 0.0);
    out_visibility = 1.0 - shadow;
}
