#version 450 core
// Shadow mask resolve, drawn twice as a full-screen triangle: once with the
// stencil test EQUAL 0 (u_shadowed = 0) and once NOTEQUAL 0 (u_shadowed = 1),
// so every pixel is written exactly once.
//   mask       RG16F: R = 1 in shadow else 0; G = shadow_strength(distance to the light; 0 for a
//              directional light) in shadow else 0
//   visibility R32F:  1 - R (1 lit, 0 shadowed); background (position alpha 0) is lit.
uniform sampler2D u_position;   // G-buffer RGBA32F: world xyz, a = covered
uniform vec4 u_light;           // homogeneous light (common/light.glsl)
uniform float u_falloff;        // metres: distance at which the strength is 0.5
uniform int u_shadowed;

#include "shadows/common/shadow_strength.glsl"
#include "common/light.glsl"
#include "shadows/common/range.glsl"

layout(location = 0) out vec2 out_mask;
layout(location = 1) out float out_visibility;

void main()
{
    vec4 p = texelFetch(u_position, ivec2(gl_FragCoord.xy), 0);
    if (u_shadowed == 0 || p.a == 0.0 || beyond_range(p.xyz)) {
        out_mask = vec2(0.0);
        out_visibility = 1.0;
        return;
    }
    out_mask = vec2(1.0, shadow_strength(light_distance(u_light, p.xyz), u_falloff));
    out_visibility = 0.0;
}
