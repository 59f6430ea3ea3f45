#version 450 core
// Shadow volume, geometry stage: one triangle with its neighbours
// (GL_TRIANGLES_ADJACENCY: v0, adj01, v1, adj12, v2, adj20) -> the faces of
// its shadow volume, extruded to infinity (w = 0), for z-fail counting.
//
// Orientation: every emitted face is counter-clockwise seen from outside its
// volume, so with two-sided stencil (back faces +1, front faces -1 where the
// depth test fails) the stencil of a pixel ends as the winding number of the
// volumes around its G-buffer point.
//
// Two rules (u_open):
//
// 0, closed caster (classic): triangles facing the light emit a near cap
//    (the triangle), a far cap (the triangle at infinity) and a side quad on
//    every edge whose neighbour does not face the light (the silhouette).
//    The volume is the union of the light-facing triangles' volumes; the
//    stencil counts how many times the ray from the point to the light enters
//    the caster (>= 1 in shadow).
//
// 1, open caster (a sheet; also any mesh with open edges): back-facing
//    triangles occlude as well, so EVERY triangle is an occluder oriented
//    toward the light (back-facing ones are flipped) and gets its own closed
//    volume (caps + 3 side quads), +1 inside. Summing those volumes, the side
//    quads on an edge shared by two triangles coincide: with equal facing the
//    two triangles run the edge in opposite directions (after flipping both
//    or neither), the quads have opposite orientation and cancel - emit
//    nothing; with different facing one triangle is flipped, they run the
//    edge in the same direction and the quads add - each triangle emits its
//    own, 2 in all; an open edge has one triangle - emit once. The stencil
//    then counts the caster's surfaces between the point and the light
//    (8-bit wrapping: exact below 256 surfaces); != 0 means shadowed.
//
// Both rules need the facing of a triangle to be computed identically by the
// triangle and by each neighbour: see silhouette.glsl (shared with the
// penumbra wedges of soft/wedge.geom).
layout(triangles_adjacency) in;
layout(triangle_strip, max_vertices = 18) out;

uniform int u_open;     // 0: closed caster rule, 1: open caster rule (see above)

in VS_OUT {
    vec3 world;
    flat int id;
    vec4 clip_near;
    vec4 clip_far;
} v[];

// u_light (the point light, world metres), facing(), triangle_facing(), edge_open(), neighbour_facing()
#include "shadows/common/silhouette.glsl"

void put(vec4 p) { gl_Position = p; EmitVertex(); }

// Side quad of the oriented edge p -> q (slots of v[]): near q, near p, far q, far p.
void side(int p, int q)
{
    put(v[q].clip_near);
    put(v[p].clip_near);
    put(v[q].clip_far);
    put(v[p].clip_far);
    EndPrimitive();
}

void main()
{
    bool f = triangle_facing();
    if (u_open == 0 && !f)
        return;
    bool flip = !f;

    // Caps: near = the triangle oriented toward the light; far = reversed, at infinity.
    if (!flip) {
        put(v[0].clip_near); put(v[2].clip_near); put(v[4].clip_near); EndPrimitive();
        put(v[0].clip_far); put(v[4].clip_far); put(v[2].clip_far); EndPrimitive();
    } else {
        put(v[0].clip_near); put(v[4].clip_near); put(v[2].clip_near); EndPrimitive();
        put(v[0].clip_far); put(v[2].clip_far); put(v[4].clip_far); EndPrimitive();
    }

    // Edges k: p = 2k -> q = 2k+2, neighbour's opposite vertex in slot 2k+1;
    // the edge is open when that slot holds this triangle's own opposite vertex.
    for (int k = 0; k < 3; ++k) {
        int p = 2 * k;
        int q = (2 * k + 2) % 6;
        bool edge = edge_open(k) || (neighbour_facing(k) != f);
        if (edge) {
            if (!flip) side(p, q); else side(q, p);
        }
    }
}
