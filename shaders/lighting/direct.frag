#version 450 core
// Direct lighting of one point light, added to the beauty target (blend ONE, ONE):
// Cook-Torrance (lighting/brdf.glsl) x irradiance color * intensity * n.l / d^2 x the light's
// visibility (its shadow mask, whatever the method). Linear HDR radiance out.
#include "lighting/brdf.glsl"

uniform sampler2D u_position;    // RGBA32F world xyz metres, a = covered
uniform sampler2D u_normal;      // RGBA16F world unit normal
uniform sampler2D u_albedo;      // RGBA16F linear base colour
uniform sampler2D u_material;    // RGBA8 r metallic, g perceptual roughness
uniform sampler2D u_visibility;  // R32F 1 lit .. 0 shadowed
uniform vec3 u_eye;
uniform vec3 u_light_position;
uniform vec3 u_light_radiance;   // color * intensity: irradiance at 1 m, normal incidence

layout(location = 0) out vec4 out_color;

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

    vec3 to_light = u_light_position - position.xyz;
    float d2 = max(dot(to_light, to_light), 1e-8);
    vec3 l = to_light * inversesqrt(d2);
    vec3 v = normalize(u_eye - position.xyz);
    vec3 brdf_cos = cook_torrance_cos(n, v, l, base_color, material.r, material.g);
    out_color = vec4(brdf_cos * (u_light_radiance / d2) * visibility, 0.0);
}
