#version 450 core
// Clears the beauty target: image based lighting on covered pixels, (0, 0, 0, 0) elsewhere
// (the skybox pass fills the background). Linear HDR radiance out. The BRDF of brdf.glsl, split sum:
//
// specular = prefiltered(R, lod = specular_lod(roughness)) * (F0 A + B)   single scattering; R the
//            mirror direction (or the dominant direction with u_dominant_direction = 1)
// multiple = F_ms (1 - E(n.v)) * irradiance(n)         the Kulla-Conty lobe (diffuse-shaped)
// diffuse  = (1 - metallic) base colour (1 - e_d(n.v)) * D_r(n)   D_r: the environment through the
//            diffuse kernel (1 - e_d(n.l)) / (1 - e_d_avg) of roughness r (the diffuse cubes, linear in r)
// with e_d = 0.04 A + B + F_ms(0.04) (1 - E): what the dielectric's specular layers do not reflect
// enters its diffuse layer.
// The multiple-scattering term takes its kernel (1 - E(n.l)) / (1 - E_avg) as 1 (measured: weighting
// it does not help, docs/runtime.md). Both are exact in a uniform environment: a white dielectric and
// a white metal under radiance L reflect L at every roughness. env_specular = the single-scattering term alone, the one the
// reflection composite replaces by (F0 A + B) x reflection.
// With IMPORTANCE = 1 the prefiltered lookup is replaced by filtered importance sampling of the
// box-filtered radiance cube (lighting/ibl_importance.glsl), still times (F0 A + B):
// specular = importance_sampled_radiance(n, v) * (F0 A + B) + the bright lists' exact specular (each
// blended in by roughness, bright_list_weight); where the multiple-scattering lobe is a visible share
// of the light (its albedo F_ms (1 - E(n.v)) from 0.3 % to 0.6 %, blended: the metals from roughness
// about 0.2) the irradiance cube in it is replaced by the environment through its own kernel
// (1 - E(n.l)) / (1 - E_avg): importance_sampled_multiple plus the lists; diffuse unchanged.
// Without an environment (u_has_environment = 0) the environment is a uniform radiance
// u_ambient and (A, B) at n.v come from the analytic fit brdf_approx (as in the composite).
// The material's occlusion (G-buffer material.b, from the occlusion map: glTF's occlusionTexture)
// multiplies all three terms, and so env_specular; the surface's emission (the G-buffer's emission
// target) is added to out_color unoccluded. The lights (direct.frag) see neither.
#include "lighting/brdf.glsl"
#include "lighting/ibl.glsl"
#if IMPORTANCE
#include "lighting/ibl_importance.glsl"
#endif

uniform sampler2D u_position;    // RGBA32F world xyz metres, a = covered
uniform sampler2D u_normal;      // RGBA16F world unit normal, facing the camera
uniform sampler2D u_albedo;      // RGBA16F linear base colour
uniform sampler2D u_material;    // RGBA8 r metallic, g perceptual roughness, b occlusion of this light
uniform sampler2D u_emission;    // RGBA16F linear emitted radiance
uniform samplerCube u_irradiance; // E / pi, linear
uniform samplerCube u_diffuse[MAX_DIFFUSE_CUBES];     // D_r / pi at roughness u_diffuse_roughness[k], linear
uniform float u_diffuse_roughness[MAX_DIFFUSE_CUBES]; // ascending, 0 first, 1 last; unused ones ignored
uniform int u_diffuse_count;                          // cubes in use, 1 .. MAX_DIFFUSE_CUBES
uniform samplerCube u_specular;   // prefiltered radiance, mip m at roughness m / (levels - 1)
uniform sampler2D u_brdf_lut;     // RG split-sum (A, B)
uniform sampler2D u_brdf_moments; // RG (A_avg, B_avg) per roughness
uniform int u_dominant_direction; // 1: look the cube up along the dominant direction
uniform int u_specular_levels;
uniform int u_has_environment;
uniform float u_environment_intensity;  // scale of the environment's radiance (manifest [environment] intensity)
uniform vec3 u_ambient;           // uniform radiance used when there is no environment
uniform vec3 u_eye;
#if IMPORTANCE
uniform samplerCube u_radiance;   // the skybox's remainder (below both tiers) with its box-filtered mip chain
// the two bright tiers (ibl_importance.glsl; runtime.gpu_environment.BRIGHT_TIERS)
uniform samplerCube u_radiance_bright[2];  // each tier's excess with its chain (u_radiance + both = the skybox's)
uniform sampler2D u_bright_texels[2];      // each tier as a list of texels
uniform int u_bright_count[2];             // texels in each list (0: the list is not read)
uniform float u_bright_width[2];           // face size of the mip each list's texels are from
uniform int u_radiance_levels;    // mips of these cubes, W^2 down to 1^2
uniform int u_samples;            // GGX visible-normal samples per pixel
uniform int u_fresnel_weights;    // 1: the weights carry F(v.h) (per channel)
uniform float u_lod_bias;         // added to 0.5 log2(Omega_s / Omega_p)
uniform int u_multiple_samples;   // cosine samples of the multiple-scattering lobe (0: the irradiance cube)
#endif

// The environment through the diffuse kernel of this roughness (its two nearest nodes, linearly).
vec3 diffuse_irradiance(vec3 n, float roughness)
{
    vec3 sum = vec3(0.0);
    for (int k = 0; k < MAX_DIFFUSE_CUBES; ++k) {
        float w = diffuse_node_weight(k, roughness, u_diffuse_roughness, u_diffuse_count);
        if (w > 0.0)
            sum += w * textureLod(u_diffuse[k], n, 0.0).rgb;
    }
    return sum;
}

layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_env_specular;  // the specular term alone, for the reflection composite

void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 position = texelFetch(u_position, pixel, 0);
    if (position.a == 0.0) {
        out_color = vec4(0.0);
        out_env_specular = vec4(0.0);
        return;
    }
    vec3 n = normalize(texelFetch(u_normal, pixel, 0).xyz);
    vec3 base_color = texelFetch(u_albedo, pixel, 0).rgb;
    vec3 material = texelFetch(u_material, pixel, 0).rgb;
    float metallic = material.r;
    float roughness = material.g;
    float occlusion = material.b;
    vec3 emission = texelFetch(u_emission, pixel, 0).rgb;
    vec3 v = normalize(u_eye - position.xyz);
    float n_dot_v = max(dot(n, v), MIN_N_DOT_V);

    vec2 ab = u_has_environment != 0 ? brdf_lut_lookup(u_brdf_lut, n_dot_v, roughness) : brdf_approx(n_dot_v, roughness);
    vec2 moments = brdf_moments_lookup(u_brdf_moments, roughness);
    Albedos albedos = brdf_albedos(base_color, metallic, ab, moments);
    vec3 irradiance_over_pi;
    vec3 diffuse_over_pi;
    vec3 prefiltered;
    vec3 multiple_radiance;           // the environment through the multiple-scattering lobe's l-half
    vec3 specular_extra = vec3(0.0);  // the importance-sampled mode's bright lists, BRDF applied
    if (u_has_environment != 0) {
        irradiance_over_pi = u_environment_intensity * texture(u_irradiance, n).rgb;
        diffuse_over_pi = u_environment_intensity * diffuse_irradiance(n, roughness);
        multiple_radiance = irradiance_over_pi;
#if IMPORTANCE
        vec3 f0 = specular_f0(base_color, metallic);
        // the multiple-scattering lobe is sampled where it is a visible share of the light: its albedo
        // F_ms (1 - E(n.v)) from 0.3 % to 0.6 % of what arrives (metals from roughness about 0.2; a
        // dielectric's lobe, F_ms(0.04) <= 0.0073, stays under it, 0.22 % at most, and keeps the irradiance
        // cube, whose kernel is off by at most the lobe itself; measured: from 1 % to 2 % left the white metal at
        // roughness 0.25 at 3.5 % instead of 2.2 % at 256 samples)
        vec3 ms_albedo = albedos.f_ms * (1.0 - albedos.e_v);
        float ms_weight = u_multiple_samples > 0
                        ? smoothstep(0.003, 0.006, max(ms_albedo.r, max(ms_albedo.g, ms_albedo.b))) : 0.0;
        // each tier: its list's weight for this lobe (its cube takes what it leaves)
        float list_weight[2];
        for (int tier = 0; tier < 2; ++tier)
            list_weight[tier] = u_bright_count[tier] > 0 ? bright_list_weight(roughness, u_bright_width[tier]) : 0.0;
        prefiltered = u_environment_intensity
                    * importance_sampled_radiance(u_radiance, u_radiance_bright[0], 1.0 - list_weight[0],
                                                  u_radiance_bright[1], 1.0 - list_weight[1],
                                                  u_radiance_levels, n, v, roughness, f0, u_samples,
                                                  u_fresnel_weights != 0, u_lod_bias);
        vec3 list_multiple = vec3(0.0);
        for (int tier = 0; tier < 2; ++tier) {
            if (list_weight[tier] > 0.0) {
                vec3 tier_multiple = vec3(0.0);
                specular_extra += (u_environment_intensity * list_weight[tier])
                    * bright_texel_specular(u_bright_texels[tier], u_bright_count[tier], n, v, roughness, f0,
                                            ms_weight > 0.0, u_brdf_lut, tier_multiple);
                list_multiple += list_weight[tier] * tier_multiple;
            }
        }
        if (ms_weight > 0.0) {
            vec3 sampled = u_environment_intensity
                * (importance_sampled_multiple(u_radiance, u_radiance_bright[0], 1.0 - list_weight[0],
                                               u_radiance_bright[1], 1.0 - list_weight[1], u_radiance_levels,
                                               u_brdf_lut, n, roughness, u_multiple_samples, u_lod_bias)
                   + list_multiple / (PI * max(1.0 - albedos.e_avg, 1e-4)));
            multiple_radiance = mix(irradiance_over_pi, sampled, ms_weight);
        }
#else
        vec3 r = reflect(-v, n);
        if (u_dominant_direction != 0)
            r = specular_dominant_direction(n, r, roughness);
        prefiltered = u_environment_intensity
                    * textureLod(u_specular, r, specular_lod(roughness, u_specular_levels,
                                                       float(textureSize(u_specular, 0).x))).rgb;
#endif
    } else {
        irradiance_over_pi = u_ambient;
        diffuse_over_pi = u_ambient;
        multiple_radiance = u_ambient;
        prefiltered = u_ambient;
    }
    vec3 specular = occlusion * (prefiltered * albedos.fss_ess + specular_extra);
    vec3 multiple = occlusion * albedos.f_ms * (1.0 - albedos.e_v) * multiple_radiance;
    vec3 diffuse = occlusion * (1.0 - metallic) * (1.0 - albedos.e_d) * base_color * diffuse_over_pi;
    out_color = vec4(diffuse + multiple + specular + emission, 1.0);
    out_env_specular = vec4(specular, 1.0);
}
