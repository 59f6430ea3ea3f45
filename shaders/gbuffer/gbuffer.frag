#version 450 core
// G-buffer targets (see runtime/passes/gbuffer.py):
//   0 position RGBA32F: world xyz metres, a = 1 covered (cleared to 0 = background)
//   1 normal   RGBA16F: world unit shading normal facing the camera, a = 1
//   2 albedo   RGBA16F: linear base colour, a = 1
//   3 material RGBA8:   r metallic, g perceptual roughness, b occlusion of the image-based light, a 1
//   4 emission RGBA16F: linear emitted radiance (factor x strength x sRGB-decoded map), a = 1

in VS_OUT {
    vec3 world;
    vec3 normal;
    vec4 tangent;
    vec2 uv;
} i;

uniform vec3 u_base_color;          // linear RGB
uniform float u_metallic;
uniform float u_roughness;
uniform int u_has_base_color_map;
uniform int u_has_mr_map;
uniform int u_has_normal_map;
uniform sampler2D u_base_color_map; // linear RGBA16F (decoded from sRGB at upload, runtime/gpu_scene.py)
uniform sampler2D u_mr_map;         // glTF packing: g roughness, b metallic (linear)
uniform sampler2D u_normal_map;     // tangent space, +Y up (OpenGL)
// Alpha (docs/scene-format.md, "Alpha"): coverage = u_base_alpha x the base colour map's alpha at
// level 0 (bilinear; the shadow passes test the same value). u_alpha_mode 0 OPAQUE, 1 MASK (cut out
// below u_alpha_cutoff), 2 BLEND (ordered dither: kept where coverage > the 4x4 Bayer threshold).
uniform int u_alpha_mode;
uniform float u_alpha_cutoff;
uniform float u_base_alpha;
uniform vec3 u_emission;            // linear radiance: emissiveFactor x emissive_strength
uniform int u_has_emissive_map;
uniform sampler2D u_emissive_map;   // linear RGBA16F (decoded from sRGB at upload)
uniform int u_has_occlusion_map;
uniform sampler2D u_occlusion_map;  // r = occlusion (linear)
uniform float u_occlusion_strength; // occlusion = 1 + strength (r - 1)

layout(location = 0) out vec4 out_position;
layout(location = 1) out vec4 out_normal;
layout(location = 2) out vec4 out_albedo;
layout(location = 3) out vec4 out_material;
layout(location = 4) out vec4 out_emission;

const float FLOAT16_MAX = 65504.0;

const float BAYER4[16] = float[16](0.0, 8.0, 2.0, 10.0, 12.0, 4.0, 14.0, 6.0,
                                   3.0, 11.0, 1.0, 9.0, 15.0, 7.0, 13.0, 5.0);

void main()
{
    if (u_alpha_mode != 0) {
        float coverage = u_base_alpha;
        if (u_has_base_color_map != 0)
            coverage *= textureLod(u_base_color_map, i.uv, 0.0).a;
        ivec2 b = ivec2(gl_FragCoord.xy) & 3;
        float threshold = u_alpha_mode == 1 ? u_alpha_cutoff : (BAYER4[b.y * 4 + b.x] + 0.5) / 16.0;
        if (u_alpha_mode == 1 ? coverage < threshold : coverage <= threshold)
            discard;
    }
    vec3 n = normalize(i.normal);
    if (u_has_normal_map != 0) {
        vec3 t = normalize(i.tangent.xyz - n * dot(n, i.tangent.xyz));
        vec3 b = cross(n, t) * (i.tangent.w < 0.0 ? -1.0 : 1.0);
        vec3 m = texture(u_normal_map, i.uv).xyz * 2.0 - 1.0;
        n = normalize(mat3(t, b, n) * m);
    }
    if (!gl_FrontFacing)
        n = -n;  // two-sided: the normal faces the viewer

    vec3 albedo = u_base_color;
    if (u_has_base_color_map != 0)
        albedo *= texture(u_base_color_map, i.uv).rgb;
    float metallic = u_metallic;
    float roughness = u_roughness;
    if (u_has_mr_map != 0) {
        vec4 mr = texture(u_mr_map, i.uv);
        roughness *= mr.g;
        metallic *= mr.b;
    }

    out_position = vec4(i.world, 1.0);
    out_normal = vec4(n, 1.0);
    out_albedo = vec4(albedo, 1.0);
    float occlusion = 1.0;
    if (u_has_occlusion_map != 0)
        occlusion = 1.0 + u_occlusion_strength * (texture(u_occlusion_map, i.uv).r - 1.0);
    vec3 emission = u_emission;
    if (u_has_emissive_map != 0)
        emission *= texture(u_emissive_map, i.uv).rgb;

    out_material = vec4(clamp(metallic, 0.0, 1.0), clamp(roughness, 0.0, 1.0), clamp(occlusion, 0.0, 1.0), 1.0);
    out_emission = vec4(min(emission, vec3(FLOAT16_MAX)), 1.0);
}
