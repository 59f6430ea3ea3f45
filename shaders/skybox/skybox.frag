#version 450 core
// Background pixels (G-buffer position.a = 0) get the environment's skybox cube (mip 0)
// in the view direction through the pixel centre; covered pixels are left untouched.
uniform sampler2D u_position;     // RGBA32F, a = covered
uniform samplerCube u_skybox;     // linear radiance
uniform int u_has_environment;
uniform float u_intensity;        // scale of the environment's radiance (manifest [environment] intensity)
uniform vec3 u_background;        // linear radiance when there is no environment
uniform vec2 u_size;              // viewport (W, H) pixels
uniform vec2 u_inv_focal;         // (1 / P[0][0], 1 / P[1][1]) of the projection
uniform mat3 u_view_to_world;     // rotation, view -> world

layout(location = 0) out vec4 out_color;

void main()
{
    if (texelFetch(u_position, ivec2(gl_FragCoord.xy), 0).a != 0.0)
        discard;
    if (u_has_environment == 0) {
        out_color = vec4(u_background, 0.0);
        return;
    }
    vec2 ndc = gl_FragCoord.xy / u_size * 2.0 - 1.0;
    vec3 direction = normalize(u_view_to_world * vec3(ndc * u_inv_focal, -1.0));
    out_color = vec4(u_intensity * textureLod(u_skybox, direction, 0.0).rgb, 0.0);
}
