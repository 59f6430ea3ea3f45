#version 450 core
// G-buffer targets (see runtime/passes/gbuffer.py):
//   0 position RGBA32F: world xyz metres, a = 1 covered (cleared to 0 = background)
//   1 normal   RGBA16F: world unit shading normal facing the camera, a = 1
//   2 albedo   RGBA16F: linear base colour, a = 1
//   3 material RGBA8:   r metallic, g perceptual roughness, b 0, a 1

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

layout(location = 0) out vec4 out_position;
layout(location = 1) out vec4 out_normal;
layout(location = 2) out vec4 out_albedo;
layout(location = 3) out vec4 out_material;

void main()
{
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
    out_material = vec4(clamp(metallic, 0.0, 1.0), clamp(roughness, 0.0, 1.0), 0.0, 1.0);
}
