#version 450 core
// Clears the beauty target: a constant ambient term on covered pixels and a
// constant background elsewhere (the skybox and IBL replace both later).
uniform sampler2D u_position;
uniform sampler2D u_albedo;
uniform sampler2D u_material;
uniform vec3 u_ambient;      // linear radiance of a uniform environment
uniform vec3 u_background;   // linear radiance where nothing is covered

layout(location = 0) out vec4 out_color;

void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    if (texelFetch(u_position, pixel, 0).a == 0.0) {
        out_color = vec4(u_background, 0.0);
        return;
    }
    vec3 albedo = texelFetch(u_albedo, pixel, 0).rgb;
    float metallic = texelFetch(u_material, pixel, 0).r;
    out_color = vec4(mix(albedo, albedo * 0.5, metallic) * u_ambient, 1.0);
}
