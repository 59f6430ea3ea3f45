#version 450 core
// Clears the beauty target: image based lighting on covered pixels, (0, 0, 0, 0) elsewhere
// (the skybox pass fills the background). Linear HDR radiance out.
//
// diffuse  = (1 - metallic) (1 - E_spec) base colour * irradiance(n)   (the cube holds E / pi)
// specular = prefiltered(reflect(-v, n), lod = roughness (levels - 1)) * E_spec
// E_spec   = F0 * A + B  (split-sum LUT at (n.v, roughness))
// The diffuse layer receives what the specular layer does not reflect (1 - E_spec), so a white
// dielectric under a uniform environment of radiance L reflects exactly L.
// Without an environment (u_has_environment = 0) the environment is a uniform radiance
// u_ambient and (A, B) come from the analytic fit brdf_approx.
#include "lighting/brdf.glsl"
#include "lighting/ibl.glsl"

uniform sampler2D u_position;    // RGBA32F world xyz metres, a = covered
uniform sampler2D u_normal;      // RGBA16F world unit normal, facing the camera
uniform sampler2D u_albedo;      // RGBA16F linear base colour
uniform sampler2D u_material;    // RGBA8 r metallic, g perceptual roughness
uniform samplerCube u_irradiance; // E / pi, linear
uniform samplerCube u_specular;   // prefiltered radiance, mip m at roughness m / (levels - 1)
uniform sampler2D u_brdf_lut;     // RG split-sum (A, B)
uniform int u_specular_levels;
uniform int u_has_environment;
uniform float u_environment_intensity;  // scale of the environment's radiance (manifest [environment] intensity)
uniform vec3 u_ambient;           // uniform radiance used when there is no environment
uniform vec3 u_eye;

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
    vec2 material = texelFetch(u_material, pixel, 0).rg;
    float metallic = material.r;
    float roughness = material.g;
    vec3 v = normalize(u_eye - position.xyz);
    float n_dot_v = max(dot(n, v), MIN_N_DOT_V);
    vec3 f0 = specular_f0(base_color, metallic);

    vec3 irradiance_over_pi;
    vec3 prefiltered;
    vec2 ab;
    if (u_has_environment != 0) {
        irradiance_over_pi = u_environment_intensity * texture(u_irradiance, n).rgb;
        vec3 r = reflect(-v, n);
        prefiltered = u_environment_intensity
                    * textureLod(u_specular, r, specular_lod(roughness, u_specular_levels)).rgb;
        ab = brdf_lut_lookup(u_brdf_lut, n_dot_v, roughness);
    } else {
        irradiance_over_pi = u_ambient;
        prefiltered = u_ambient;
        ab = brdf_approx(n_dot_v, roughness);
    }
    vec3 e_spec = f0 * ab.x + ab.y;
    vec3 diffuse = (1.0 - metallic) * (vec3(1.0) - e_spec) * base_color * irradiance_over_pi;
    vec3 specular = prefiltered * e_spec;
    out_color = vec4(diffuse + specular, 1.0);
    out_env_specular = vec4(specular, 1.0);
}
