#version 450 core
// Shadow map resolve: one full-screen triangle; per G-buffer point, PCF
// against the distance cube (see runtime/passes/shadows/map.py for the
// formulas and their defaults).
//   mask       RG16F: R = fraction of the PCF taps in shadow (0 lit .. 1
//              umbra); G = shadow_strength(distance to the light) where R > 0, else 0
//   visibility R32F:  1 - R; background (position alpha 0) is lit (mask 0, visibility 1).
//
// PCF_TAPS (a #define from the pass): taps on a fixed Vogel disk of radius
// u_pcf_radius texels in the plane of the lookup direction's face:
// tap i at radius u_pcf_radius * sqrt((i + 0.5) / N), angle i * golden angle. A tap
// leaving the face continues on the neighbouring face (each tap picks its
// own face), and compares one texel (nearest).
#include "shadows/common/cube.glsl"
#include "shadows/common/shadow_strength.glsl"
#include "shadows/common/range.glsl"

uniform sampler2DArray u_cube;  // R32F (R, R, 6): distance light -> nearest caster, +inf = none
uniform sampler2D u_position;   // G-buffer RGBA32F: world xyz, a = covered
uniform sampler2D u_normal;     // G-buffer RGBA16F: world unit normal (faces the camera)
uniform vec3 u_light;           // world metres
uniform float u_falloff;        // metres: strength 0.5 at this distance
uniform float u_resolution;     // R, texels per face edge
uniform float u_pcf_radius;     // texels
uniform float u_normal_offset;  // texels (x sin theta)
uniform float u_constant_bias;  // texels
uniform float u_slope_bias;     // texels per unit tan theta
uniform float u_max_slope;      // clamp of tan theta

layout(location = 0) out vec2 out_mask;
layout(location = 1) out float out_visibility;

const float GOLDEN_ANGLE = 2.39996322972865332;

float stored_distance(vec3 r)
{
    return texelFetch(u_cube, cube_texel(r, u_resolution), 0).r;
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
    // Slope term only where the surface faces the light (else it only leaks light).
    float tan_t = cos_t > 0.0 ? min(sin_t / max(cos_t, 1e-6), u_max_slope) : 0.0;
    float texel_per_metre = 2.0 / u_resolution;  // world size of one texel at 1 m (face centre)

    // Normal offset: move the receiver along its normal, more at grazing light.
    float offset = u_normal_offset * texel_per_metre * d0 * sin_t;
    vec3 q = p.xyz + n * offset;
    vec3 r = q - u_light;
    float d = length(r);
    float bias = texel_per_metre * d * (u_constant_bias + u_slope_bias * tan_t);
    float reference = d - bias;

    // PCF on the face of r: offsets along that face's U, V axes, in texels.
    int f = cube_face(r);
    float ma = dot(r, FACE_A[f]);
    vec3 du = FACE_U[f] * (ma * texel_per_metre * u_pcf_radius);
    vec3 dv = FACE_V[f] * (ma * texel_per_metre * u_pcf_radius);
    int shadowed = 0;
    for (int i = 0; i < PCF_TAPS; ++i) {
        float rad = sqrt((float(i) + 0.5) / float(PCF_TAPS));
        float ang = float(i) * GOLDEN_ANGLE;
        vec3 tap = r + du * (rad * cos(ang)) + dv * (rad * sin(ang));
        if (stored_distance(tap) < reference)
            ++shadowed;
    }
    float shadow = float(shadowed) / float(PCF_TAPS);
    out_mask = vec2(shadow, shadow > 0.0 ? shadow_strength(d0, u_falloff) : 0.0);
    out_visibility = 1.0 - shadow;
}
