#version 450 core
// Level 0 of the reflection mip chains (docs/ssr.md, "Mip chain"):
//   colour chain: PREMULTIPLIED 1: (c * m, m); PREMULTIPLIED 0 (the original rule): (c, m)
//   aux chain:    (s, L a, a, 0)
// from the trace's lobe output (c m, m): m = the mirror ray's confidence, or where lobe rays were
// sent their confidence-weighted on-screen share, c the colour they saw; s = 1 where the pixel
// sent a ray (covered, roughness < cutoff), 0 elsewhere: the reflecting surface. The ray length
// L and a are the mirror ray's length and confidence (the composite's mean ray length is L a / a).
layout(local_size_x = 8, local_size_y = 8) in;
layout(rgba16f, binding = 0) uniform writeonly image2D u_colour;
layout(rgba16f, binding = 1) uniform writeonly image2D u_aux;
uniform sampler2D u_lobe;       // RGBA32F lobe: (colour * m, m)
uniform sampler2D u_ssr;        // RGBA32F mirror ray: (colour, confidence)
uniform sampler2D u_ray;        // R32F hit distance
uniform sampler2D u_position;
uniform sampler2D u_material;
uniform ivec2 u_size;
uniform float u_cutoff;

void main()
{
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_size)))
        return;
    vec4 lobe = texelFetch(u_lobe, p, 0);
    float m = lobe.a;
    float s = float(texelFetch(u_position, p, 0).a > 0.5 && texelFetch(u_material, p, 0).g < u_cutoff);
#if PREMULTIPLIED
    imageStore(u_colour, p, lobe);
#else
    imageStore(u_colour, p, vec4(m > 0.0 ? lobe.rgb / m : vec3(0.0), m));
#endif
    float a = texelFetch(u_ssr, p, 0).a;
    imageStore(u_aux, p, vec4(s, texelFetch(u_ray, p, 0).r * a, a, 0.0));
}
