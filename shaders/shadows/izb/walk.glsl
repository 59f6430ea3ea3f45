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
uniform sampler2D u_position;   // G-buffer RGBA32F: world xyz, a = covered
uniform vec3 u_light;           // world metres
uniform float u_bias;           // metres: occluders closer than this to the receiver do not count
uniform int u_width;            // eye W

void walk_texel(int face, ivec2 t, vec3 v[3])
{
    vec3 e0 = cross(v[0], v[1]), e1 = cross(v[1], v[2]), e2 = cross(v[2], v[0]);
    vec3 n = cross(v[1] - v[0], v[2] - v[0]);
    vec4 plane = vec4(n, dot(n, v[0]));
    uint link = head_data[(face * LIGHT_RES + t.y) * LIGHT_RES + t.x];
    while (link != 0u) {
        node nd = nodes[link - 1u];
        link = nd.link;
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
        if (s > 0.0 && hit < len - u_bias)
            atomicMin(depth[nd.vp_pos.y * uint(u_width) + nd.vp_pos.x], floatBitsToUint(hit));
    }
}
