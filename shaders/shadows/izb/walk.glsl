// Irregular z-buffer, the list walk of step 2, shared by the fragment-stage
// walk (default) and the geometry-stage walk (WALK_IN_GEOMETRY).
//
// One light texel touched by one caster triangle (a, b, c relative to the
// light). For each node of the texel's list (an eye pixel's exact world point
// p, read from the G-buffer at vp_pos): the segment light -> p crosses the
// triangle when p - light lies inside the triangle's cone (the three side
// planes through the light, either winding, so both faces count) and the hit
// on the triangle's plane is at s with 0 < s, s |p - light| < |p - light| -
// u_bias. A hit keeps its distance from the light, atomicMin'd as float bits
// into the node's eye pixel.
//
// IZB_ORTHO (a directional light; a, b, c are world points): the ray
// p + s (-direction), s > 0, crosses the triangle when p lies inside the
// triangle's prism along the direction (the three side planes parallel to it,
// either winding) and the hit is at s > u_bias; the hit keeps s, the distance
// from the receiver to the occluder.
//
// ALPHA_TESTED (an alpha-tested caster, docs/hard-shadows.md "Cut-outs"): a hit counts only where
// the triangle is not cut out at it: its uv is walk_uv interpolated with the hit's barycentrics,
// which are the three edge functions over their sum (each is the volume, or in IZB_ORTHO the
// projected area, of the sub-triangle opposite one vertex), tested by common/alpha_test.glsl.
uniform sampler2D u_position;   // G-buffer RGBA32F: world xyz, a = covered
#ifdef ALPHA_TESTED
#include "common/alpha_test.glsl"
vec2 walk_uv[3];                // the triangle's vertex uvs (set by the caller before walk_texel)

// d = (d0, d1, d2), the edge functions of edges (v0 v1), (v1 v2), (v2 v0) at the point.
bool hit_cut_out(float d0, float d1, float d2)
{
    float sum = d0 + d1 + d2;
    if (sum == 0.0)
        return false;
    return alpha_cut_out((d1 * walk_uv[0] + d2 * walk_uv[1] + d0 * walk_uv[2]) / sum);
}
#define CUT_OUT(d0, d1, d2) hit_cut_out(d0, d1, d2)
#else
#define CUT_OUT(d0, d1, d2) false
#endif
uniform float u_bias;           // metres: occluders closer than this to the receiver do not count
uniform int u_width;            // eye W
#ifdef IZB_ORTHO
uniform vec3 u_direction;       // unit: the way the light travels
#else
uniform vec3 u_light;           // world metres
#endif

void walk_texel(int face, ivec2 t, vec3 v[3])
{
#ifdef IZB_ORTHO
    vec3 d = u_direction;
    vec3 e0 = cross(d, v[1] - v[0]), e1 = cross(d, v[2] - v[1]), e2 = cross(d, v[0] - v[2]);
    vec3 n = cross(v[1] - v[0], v[2] - v[0]);
    float n_d = dot(n, d);
    if (n_d == 0.0)
        return;   // parallel to the rays: crossed by none of them (edge-on)
#else
    vec3 e0 = cross(v[0], v[1]), e1 = cross(v[1], v[2]), e2 = cross(v[2], v[0]);
    vec3 n = cross(v[1] - v[0], v[2] - v[0]);
    vec4 plane = vec4(n, dot(n, v[0]));
#endif
    uint link = head_data[(face * LIGHT_RES + t.y) * LIGHT_RES + t.x];
    while (link != 0u) {
        node nd = nodes[link - 1u];
        link = nd.link;
#ifdef IZB_ORTHO
        vec3 p = texelFetch(u_position, ivec2(nd.vp_pos), 0).xyz;
        float d0 = dot(p - v[0], e0), d1 = dot(p - v[1], e1), d2 = dot(p - v[2], e2);
        if (!((d0 >= 0.0 && d1 >= 0.0 && d2 >= 0.0) || (d0 <= 0.0 && d1 <= 0.0 && d2 <= 0.0)))
            continue;
        float s = dot(n, p - v[0]) / n_d;   // dot(n, p - s d - v0) = 0
        if (s > u_bias && !CUT_OUT(d0, d1, d2))
            atomicMin(depth[nd.vp_pos.y * uint(u_width) + nd.vp_pos.x], floatBitsToUint(s));
#else
        vec3 p = texelFetch(u_position, ivec2(nd.vp_pos), 0).xyz - u_light;
        float d0 = dot(p, e0), d1 = dot(p, e1), d2 = dot(p, e2);
        if (!((d0 >= 0.0 && d1 >= 0.0 && d2 >= 0.0) || (d0 <= 0.0 && d1 <= 0.0 && d2 <= 0.0)))
            continue;
        float np = dot(plane.xyz, p);
        if (np == 0.0)
            continue;
        float s = plane.w / np;
        float len = length(p);
        float hit = s * len;
        if (s > 0.0 && hit < len - u_bias && !CUT_OUT(d0, d1, d2))
            atomicMin(depth[nd.vp_pos.y * uint(u_width) + nd.vp_pos.x], floatBitsToUint(hit));
#endif
    }
}
