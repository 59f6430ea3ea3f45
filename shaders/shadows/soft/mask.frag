#version 450 core
// Soft shadow mask, one full-screen triangle after the wedges were counted
// (u_counts; a float count, so it cannot wrap): count 0 copies the hard mask
// of the light's centre (the shadow volume pass's output); inside a wedge
// (count != 0) writes the penumbra class:
//   mask RG16F: R = 1 umbra (hard shadow outside every wedge), 0.5 penumbra
//               (inside a wedge), 0 lit; G = shadow_strength(distance to
//               the light's centre; 0 for a directional light: strength 1)
//               where R > 0, else 0.
// Background (position alpha 0): mask 0.
uniform sampler2D u_position;   // G-buffer RGBA32F: world xyz, a = covered
uniform sampler2D u_hard;       // RG16F hard mask of the light's centre
uniform vec4 u_light;           // homogeneous light (common/light.glsl): (centre, 1) or (-direction, 0)
uniform float u_falloff;        // metres: strength 0.5 at this distance
uniform sampler2D u_counts;     // R32F: the number of wedges around the point (wedges step)

#include "shadows/common/shadow_strength.glsl"
#include "common/light.glsl"

layout(location = 0) out vec2 out_mask;

void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 p = texelFetch(u_position, pixel, 0);
    if (p.a == 0.0) {
        out_mask = vec2(0.0);
        return;
    }
    if (texelFetch(u_counts, pixel, 0).r == 0.0) {
        out_mask = texelFetch(u_hard, pixel, 0).rg;
        return;
    }
    out_mask = vec2(0.5, shadow_strength(light_distance(u_light, p.xyz), u_falloff));
}
