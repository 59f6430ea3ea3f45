#version 450 core
// Level 0 of the reflection mip chains (docs/ssr.md, "Mip chain"), one fragment per frame pixel, into
// the two chains' level 0 as colour targets (llvmpipe writes colour outputs a SIMD group at a time, where a
// compute shader's image stores go lane by lane: docs/ssr-measurements.md, "The fixed overhead"), from the trace's
// mirror ray (ssr = (c, A): c the colour at the hit, A its confidence):
//   colour chain (c A, A) with PREMULTIPLIED 1, (c, A) with PREMULTIPLIED 0 (the original rule);
//     the composite mixes the cube in by 1 - mask on the pixels below the glossy rays' roughness;
//   aux chain: (s, L a, a, m) with s = 1 where the pixel sent a ray (covered, roughness < cutoff;
//     the reflecting surface), L and a the mirror ray's length and confidence (the composite's
//     mean ray length is L a / a), m = A s.
layout(location = 0) out vec4 out_colour;   // RGBA16F
layout(location = 1) out vec4 out_aux;      // RGBA16F
uniform sampler2D u_ssr;        // RGBA32F mirror ray: (colour, confidence)
uniform sampler2D u_ray;        // R32F hit distance
uniform sampler2D u_position;
uniform sampler2D u_material;
uniform float u_cutoff;

void main()
{
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec4 mirror = texelFetch(u_ssr, p, 0);
    float roughness = texelFetch(u_material, p, 0).g;
    float s = float(texelFetch(u_position, p, 0).a > 0.5 && roughness < u_cutoff);
    float m = mirror.a;
#if PREMULTIPLIED
    out_colour = vec4(mirror.rgb * m, m);
#else
    out_colour = mirror;
#endif
    out_aux = vec4(s, texelFetch(u_ray, p, 0).r * m, m, m * s);
}
