#version 450 core
// Irregular z-buffer, step 3: the mask from light_depth, one full-screen triangle.
//   mask       RG16F: R = 1 in shadow else 0; G = shadow_strength(distance to the light) in shadow else 0
//              (IZB_ORTHO, a directional light: distance 0, G = 1)
//   visibility R32F:  1 - R (1 lit, 0 shadowed); background (position alpha 0) is lit.
#include "izb.glsl"
#include "shadows/common/shadow_strength.glsl"

uniform sampler2D u_position;   // G-buffer RGBA32F: world xyz, a = covered
#ifndef IZB_ORTHO
uniform vec3 u_light;           // world metres
#endif
uniform float u_falloff;        // metres: distance at which the strength is 0.5
uniform int u_width;            // eye W

layout(location = 0) out vec2 out_mask;
layout(location = 1) out float out_visibility;

void main()
{
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 p = texelFetch(u_position, px, 0);
    if (p.a == 0.0 || depth[px.y * u_width + px.x] == IZB_EMPTY) {
        out_mask = vec2(0.0);
        out_visibility = 1.0;
        return;
    }
#ifdef IZB_ORTHO
    out_mask = vec2(1.0, shadow_strength(0.0, u_falloff));   // a directional light: full strength
#else
    out_mask = vec2(1.0, shadow_strength(distance(p.xyz, u_light), u_falloff));
#endif
    out_visibility = 0.0;
}
