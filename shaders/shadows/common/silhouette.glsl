// Silhouette tests shared by the geometry shaders that read a caster's
// GL_TRIANGLES_ADJACENCY stream (v0, adj01, v1, adj12, v2, adj20): the
// shadow volumes (volume/volume.geom) and the penumbra wedges
// (soft/wedge.geom). Both must agree on which edges are silhouettes.
//
// Include after `layout(triangles_adjacency) in;` and the input block
//     in VS_OUT { vec3 world; flat int id; ... } v[];
// (volume/volume.vert). Declares u_light, the homogeneous light tested against
// (common/light.glsl: a point light or the centre of a sphere light (w = 1), a directional light (w = 0)).
//
// The facing of a triangle must be computed identically by the triangle and
// by each neighbour (else a silhouette edge is seen by one side only and the
// volume leaks): facing() rotates the vertices to start at the smallest
// index and evaluates one `precise` expression, so every invocation computes
// bit-identical results from identical inputs.

uniform vec4 u_light;   // (position, 1) world metres, or (-direction, 0)

#include "common/light.glsl"

// True when the triangle (a, b, c), counter-clockwise, faces the light.
bool facing(int ia, int ib, int ic, vec3 a, vec3 b, vec3 c)
{
    if (ib < ia && ib < ic) {
        vec3 t = a; a = b; b = c; c = t;
    } else if (ic < ia && ic < ib) {
        vec3 t = c; c = b; b = a; a = t;
    }
    precise vec3 n = cross(b - a, c - a);
    precise float d = dot(n, toward_light(u_light, a));
    return d > 0.0;
}

// Whether this invocation's triangle (slots 0, 2, 4) faces the light.
bool triangle_facing()
{
    return facing(v[0].id, v[2].id, v[4].id, v[0].world, v[2].world, v[4].world);
}

// Edge k runs from slot p = 2k to q = (2k + 2) % 6; slot 2k + 1 holds the
// neighbour's opposite vertex. The edge is open when that slot holds this
// triangle's own opposite vertex (slot (2k + 4) % 6).
bool edge_open(int k)
{
    return v[2 * k + 1].id == v[(2 * k + 4) % 6].id;
}

// Whether the neighbour across edge k (not open), counter-clockwise (q, p, s), faces the light.
bool neighbour_facing(int k)
{
    int p = 2 * k;
    int s = 2 * k + 1;
    int q = (2 * k + 2) % 6;
    return facing(v[q].id, v[p].id, v[s].id, v[q].world, v[p].world, v[s].world);
}
