#version 450 core
// Level 0 of the reflection mip chains (docs/ssr.md, "Mip chain"):
//   colour chain: PREMULTIPLIED 1: (ssr.rgb * m, m); PREMULTIPLIED 0 (the original rule): (ssr.rgb, m)
//   aux chain:    (s, ray length * m, 0, 0)
// with m = the trace's confidence and s = 1 where the pixel sent a ray (covered, roughness <
// cutoff), 0 elsewhere: the reflecting surface.
layout(local_size_x = 8, local_size_y = 8) in;
layout(rgba16f, binding = 0) uniform writeonly image2D u_colour;
layout(rgba16f, binding = 1) uniform writeonly image2D u_aux;
uniform sampler2D u_ssr;        // RGBA32F (colour, confidence)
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
    vec4 ssr = texelFetch(u_ssr, p, 0);
    float m = ssr.a;
    float s = float(texelFetch(u_position, p, 0).a > 0.5 && texelFetch(u_material, p, 0).g < u_cutoff);
#if PREMULTIPLIED
    imageStore(u_colour, p, vec4(ssr.rgb * m, m));
#else
    imageStore(u_colour, p, vec4(ssr.rgb, m));
#endif
    imageStore(u_aux, p, vec4(s, texelFetch(u_ray, p, 0).r * m, 0.0, 0.0));
}
