#version 450 core
// Direct lighting of one point light, added to the beauty target (blend ONE, ONE).
// Placeholder model until PBR: Lambert diffuse + energy-normalised Blinn-Phong,
// times the light's visibility (its shadow mask, whatever the method).
uniform sampler2D u_position;    // RGBA32F world xyz metres, a = covered
uniform sampler2D u_normal;      // RGBA16F world unit normal
uniform sampler2D u_albedo;      // RGBA16F linear base colour
uniform sampler2D u_material;    // RGBA8 r metallic, g perceptual roughness
uniform sampler2D u_visibility;  // R32F 1 lit .. 0 shadowed
uniform vec3 u_eye;
uniform vec3 u_light_position;
uniform vec3 u_light_radiance;   // color * intensity: radiance at 1 m is this / 1 m^2

layout(location = 0) out vec4 out_color;

const float PI = 3.14159265358979;

void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 position = texelFetch(u_position, pixel, 0);
    if (position.a == 0.0) {
        discard;
    }
    vec3 n = normalize(texelFetch(u_normal, pixel, 0).xyz);
    vec3 albedo = texelFetch(u_albedo, pixel, 0).rgb;
    vec2 material = texelFetch(u_material, pixel, 0).rg;
    float visibility = texelFetch(u_visibility, pixel, 0).r;

    vec3 to_light = u_light_position - position.xyz;
    float d2 = max(dot(to_light, to_light), 1e-8);
    vec3 l = to_light * inversesqrt(d2);
    vec3 v = normalize(u_eye - position.xyz);
    vec3 h = normalize(l + v);
    float n_dot_l = max(dot(n, l), 0.0);

    float metallic = material.r;
    float alpha = max(material.g * material.g, 1e-3);
    float shininess = 2.0 / (alpha * alpha) - 2.0;          // Blinn-Phong exponent matching GGX alpha
    vec3 f0 = mix(vec3(0.04), albedo, metallic);
    vec3 diffuse = (1.0 - metallic) * albedo / PI;
    vec3 specular = f0 * (shininess + 8.0) / (8.0 * PI) * pow(max(dot(n, h), 0.0), shininess);

    vec3 irradiance = u_light_radiance / d2 * n_dot_l;
    out_color = vec4((diffuse + specular) * irradiance * visibility, 0.0);
}
