#version 450 core
// Direct lighting of one light, added to lit (and to the lights' own target, direct) (blend ONE, ONE):
// The BRDF of lighting/brdf.glsl (single + multiple scattering + diffuse) x irradiance x the light's
// visibility (its shadow mask, whatever the method). Irradiance: color * intensity * n.l / d^2 for a
// light at a position (times the cone falloff of a spot, and KHR_lights_punctual's range window
// clamp(1 - (d / range)^4, 0, 1)^2 when u_light_range > 0), color * intensity * n.l for a directional one.
// The albedos it needs come from the split-sum LUT at n.v and n.l and its moments. Linear HDR out.
#include "lighting/brdf.glsl"
#include "lighting/ibl.glsl"
#include "common/light.glsl"
#include "lighting/direct_light.glsl"

uniform sampler2D u_position;    // RGBA32F world xyz metres, a = covered
uniform sampler2D u_normal;      // RGBA16F world unit normal
uniform sampler2D u_albedo;      // RGBA16F linear base colour
uniform sampler2D u_material;    // RGBA8 r metallic, g perceptual roughness
uniform sampler2D u_visibility;  // R32F 1 lit .. 0 shadowed
uniform sampler2D u_brdf_lut;    // RG split-sum (A, B): the environment's, or the pass's own
uniform sampler2D u_brdf_moments; // RG (A_avg, B_avg) per roughness
uniform vec3 u_eye;
uniform vec4 u_light;            // homogeneous: (position, 1), or (-direction, 0) for a directional light
uniform vec3 u_light_radiance;   // color * intensity: irradiance at 1 m (directional: anywhere), normal incidence
uniform vec3 u_spot_direction;   // unit, the way a spot points
uniform vec2 u_spot_cone;        // (scale, offset) of spot_falloff; (0, 1) for lights without a cone
uniform float u_light_range;     // metres; 0 = unbounded (and always for a directional light)

layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_direct;  // the same, into the lights' own target (LightingPass(direct=True))

void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 position = texelFetch(u_position, pixel, 0);
    if (position.a == 0.0) {
        discard;
    }
    vec3 n = normalize(texelFetch(u_normal, pixel, 0).xyz);
    vec3 base_color = texelFetch(u_albedo, pixel, 0).rgb;
    vec2 material = texelFetch(u_material, pixel, 0).rg;
    float visibility = texelFetch(u_visibility, pixel, 0).r;

    vec3 l;
    bool reached;
    vec3 incident = light_incident(u_light, u_light_radiance, u_spot_direction, u_spot_cone, u_light_range,
                                   position.xyz, l, reached);
    vec3 v = normalize(u_eye - position.xyz);
    float metallic = material.r;
    float roughness = material.g;
    Albedos albedos = direct_albedos(u_brdf_lut, u_brdf_moments, n, v, base_color, metallic, roughness);
    vec2 ab_l = brdf_lut_lookup(u_brdf_lut, max(dot(n, l), 0.0), roughness);
    vec3 brdf_cos = cook_torrance_cos(n, v, l, base_color, metallic, roughness, albedos, ab_l);
    out_color = vec4(brdf_cos * incident * visibility, 0.0);
    out_direct = out_color;
}
