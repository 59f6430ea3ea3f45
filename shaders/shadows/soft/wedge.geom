#version 450 core
// Penumbra wedges, geometry stage: one caster triangle with its neighbours
// (GL_TRIANGLES_ADJACENCY, as the shadow volumes read it) -> one closed wedge
// per silhouette edge it owns, extruded to infinity (w = 0) or cut at its caster's clamping plane
// (common/wedge_clamp.glsl), for z-fail
// counting in the stencil exactly like the volumes (two-sided: back faces +1,
// front faces -1 where the depth test fails). A pixel whose G-buffer point
// lies inside at least one wedge ends with stencil != 0 (8-bit wrapping:
// exact below 256 overlapping wedges).
//
// Silhouettes are those of the light's centre, with the volume's rules
// (silhouette.glsl, u_open as in volume/volume.geom), each edge taken
// once: an open edge by its only triangle (closed rule: if it faces the
// light), an edge between a light-facing and a non-facing triangle by the
// light-facing one.
//
// The wedge of the edge e0 -> e1 (d its unit direction), light sphere of
// centre c = u_light and radius r = u_radius, is the convex region bounded by
// four planes, all tangent to the light sphere (Akenine-Moller & Assarsson
// 2002, with conservative side planes):
//   front and back: the two planes through the edge's line tangent to the
//     sphere. With m = the part of c - e0 perpendicular to d, h = |m|,
//     b = m / h, q = d x b, sin(beta) = r / h, their inward normals are
//     q cos(beta) - b sin(beta) and -q cos(beta) - b sin(beta); the region
//     between them beyond the edge is the part of space from which the edge's
//     line crosses the light.
//   sides: at each end e (edge running along t, unit, from e into the edge),
//     a0 = (e - c) / |e - c|, u = t without its a0 part (unit),
//     sin(theta) = r / |e - c|: the plane through e containing the direction
//     a0 x u and tangent to the sphere on the far side from the edge, inward
//     normal u cos(theta) + a0 sin(theta). It leaves the whole cone of light
//     rays through e inside the wedge, so the wedges of two edges meeting at
//     a silhouette vertex overlap there instead of leaving a gap.
// Its surface: the front quad (e0, e1, F1, F0), the back quad (e1, e0, B0,
// B1), the side triangles (e0, F0, B0) and (e1, B1, F1) and the quad at
// infinity (F0, F1, B1, B0), where F_i, B_i are the directions (w = 0) of the
// lines where the front / back plane meets the side plane at e_i, pointed
// away from the light. The faces share their edges in opposite directions
// (a closed, consistently oriented surface); the whole wedge is flipped when
// the front quad's normal d x F1 points inward, so faces are counter-
// clockwise seen from outside.
//
// A directional light (u_light = (-direction, 0), a disc of angular radius
// theta around -direction, u_radius = sin(theta)) is the limit of a sphere
// of radius D sin(theta) at distance D -> infinity along -direction: every
// formula above holds unchanged with c - e replaced by toward_light(u_light,
// e) (the unit vector -direction, so r / |c - e| -> sin(theta)) and e - c by
// from_light(u_light, e). Then the front and back planes are the planes
// through the edge's line tangent to the cone of half-angle theta around
// -direction (sin(beta) = sin(theta) / h, h the sine of the angle between
// the edge and the light), and the side planes make the angle theta with
// the light's direction. For w = 1 both helpers compute exactly c - e and
// e - c (p * 1.0 is exact): the sphere's wedges are unchanged bit for bit.
//
// No wedge where it is undefined: an edge whose line passes through the
// light sphere (h <= r), an end inside the sphere, an edge along a light ray
// (directional: an edge within theta of the light's direction, h <= sin(theta)).
// Wedges are independent: each knows only its own edge (see docs/soft-shadows.md).
layout(triangles_adjacency) in;
layout(triangle_strip, max_vertices = 54) out;  // 3 wedges x (4 + 4 + 3 + 3 + 4)

uniform mat4 u_view_proj;   // world -> clip, infinite far plane
uniform float u_radius;     // w = 1: light sphere radius, metres (> 0); w = 0: sin(theta) of the disc (> 0)
uniform int u_open;         // 0: closed caster rule, 1: open caster rule

in VS_OUT {
    vec3 world;
    flat int id;
    vec4 clip_near;
    vec4 clip_far;
} v[];

// u_light (the light's centre, homogeneous), facing(), triangle_facing(), edge_open(), neighbour_facing();
// toward_light(), from_light() of common/light.glsl
#include "shadows/common/silhouette.glsl"
#include "shadows/common/wedge_clamp.glsl"

const float MARGIN = 1.001;  // keep clear of tangency to the sphere

void put(vec4 p) { gl_Position = p; EmitVertex(); }
void tri(vec4 a, vec4 b, vec4 c) { put(a); put(b); put(c); EndPrimitive(); }
// Quad a, b, c, d in polygon order (as a strip a, b, d, c).
void quad(vec4 a, vec4 b, vec4 c, vec4 d) { put(a); put(b); put(d); put(c); EndPrimitive(); }

// Side plane at the end e of an edge that runs along t from e: inward normal n,
// light-ray direction a through e. False where the plane is undefined.
bool side_plane(vec3 e, vec3 t, out vec3 n, out vec3 a)
{
    a = from_light(u_light, e);
    float dist = length(a);
    n = vec3(0.0);
    if (dist <= u_radius * MARGIN)
        return false;
    a /= dist;
    vec3 u = t - dot(t, a) * a;
    float lu = length(u);
    if (lu < 1e-6)
        return false;
    u /= lu;
    float s = u_radius / dist;
    n = u * sqrt(1.0 - s * s) + a * s;
    return true;
}

// Direction of the line where two planes through the same point meet, away from the light.
vec3 ray(vec3 n1, vec3 n2, vec3 away)
{
    vec3 r = normalize(cross(n1, n2));
    return dot(r, away) < 0.0 ? -r : r;
}

void wedge(vec3 e0, vec3 e1)
{
    vec3 d = e1 - e0;
    float len = length(d);
    if (len <= 0.0)
        return;
    d /= len;
    vec3 m = toward_light(u_light, e0);
    m -= dot(m, d) * d;
    float h = length(m);
    if (h <= u_radius * MARGIN)
        return;
    vec3 b = m / h;
    vec3 q = cross(d, b);
    float sb = u_radius / h;
    float cb = sqrt(1.0 - sb * sb);
    vec3 n_front = q * cb - b * sb;
    vec3 n_back = -q * cb - b * sb;
    vec3 n0, a0, n1, a1;
    if (!side_plane(e0, d, n0, a0) || !side_plane(e1, -d, n1, a1))
        return;
    vec4 E0 = u_view_proj * vec4(e0, 1.0);
    vec4 E1 = u_view_proj * vec4(e1, 1.0);
    vec3 f0 = ray(n_front, n0, a0), f1 = ray(n_front, n1, a1);
    vec3 b0 = ray(n_back, n0, a0), b1 = ray(n_back, n1, a1);
    // Clamped to u_clamp (common/wedge_clamp.glsl): the cut wedge is closed, its winding unchanged inside.
    bool clamped = wedge_clamped(e0, e1, f0, b0, f1, b1);
    vec4 F0 = wedge_far(u_view_proj, e0, f0, clamped);
    vec4 F1 = wedge_far(u_view_proj, e1, f1, clamped);
    vec4 B0 = wedge_far(u_view_proj, e0, b0, clamped);
    vec4 B1 = wedge_far(u_view_proj, e1, b1, clamped);
    if (dot(cross(d, f1), n_front) < 0.0) {
        quad(E0, E1, F1, F0);  // front
        quad(E1, E0, B0, B1);  // back
        tri(E0, F0, B0);       // side at e0
        tri(E1, B1, F1);       // side at e1
        quad(F0, F1, B1, B0);  // at infinity (or on the clamping plane)
    } else {
        quad(F0, F1, E1, E0);
        quad(B1, B0, E0, E1);
        tri(B0, F0, E0);
        tri(F1, B1, E1);
        quad(B0, B1, F1, F0);
    }
}

void main()
{
    bool f = triangle_facing();
    if (u_open == 0 && !f)
        return;
    for (int k = 0; k < 3; ++k) {
        bool owned = edge_open(k) ? true : (f && !neighbour_facing(k));
        if (owned)
            wedge(v[2 * k].world, v[(2 * k + 2) % 6].world);
    }
}
