#version 450 core
// Irregular z-buffer, step 1: every covered eye pixel becomes a node in the
// list of the light texel its exact world point projects into (a cube face
// around the light, the one face over a spot's cone with IZB_SPOT, or with IZB_ORTHO the directional light's one grid).
layout(local_size_x = 8, local_size_y = 8) in;
#include "shadows/common/cube.glsl"
#include "izb.glsl"
#include "faces.glsl"
#include "shadows/common/range.glsl"
#ifdef IZB_ORTHO
#include "ortho.glsl"
#else
uniform vec3 u_light;           // world metres
#endif

uniform sampler2D u_position;   // G-buffer RGBA32F: world xyz, a = covered
uniform ivec2 u_size;           // eye W, H
uniform ivec4 u_rect;           // the pixels dispatched: x0, y0, x1, y1 (end exclusive; the light's range rectangle)
uniform uint u_bank;            // nodes per counter bank

void main()
{
    ivec2 px = u_rect.xy + ivec2(gl_GlobalInvocationID.xy);
    if (px.x >= u_rect.z || px.y >= u_rect.w)
        return;
    vec4 p = texelFetch(u_position, px, 0);
    if (beyond_range(p.xyz))
        return;  // the light adds nothing there: no node
#ifdef IZB_ORTHO
    vec2 origin, scale;
    if (p.a == 0.0 || !ortho_grid(origin, scale))
        return;
    int f = 0;
    vec2 lp = (light_xy(p.xyz) - origin) * scale;
#else
    vec3 r = p.xyz - u_light;
    if (p.a == 0.0 || r == vec3(0.0))
        return;
    int f = light_face(r);
    if (f < 0)
        return;
    float ma = dot(r, face_a(f));
    vec2 lp = (0.5 * vec2(dot(r, face_u(f)), dot(r, face_v(f))) / ma + 0.5) * float(LIGHT_RES);
#endif
    ivec2 t = clamp(ivec2(floor(lp)), ivec2(0), ivec2(LIGHT_RES - 1));
    uint pixel = uint(px.y * u_size.x + px.x);
    uint bank = pixel % uint(CLUST);
    uint n = bank * u_bank + atomicAdd(counters[bank], 1u);
    uint texel = uint((f * LIGHT_RES + t.y) * LIGHT_RES + t.x);
    uint next = atomicExchange(head_data[texel], n + 1u);
    nodes[n].link = next;
    nodes[n].vp_pos = uvec2(px);
    nodes[n].lp_pos = lp;
}
