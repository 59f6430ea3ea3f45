#version 450 core
// Wedge method, step `wedges`, geometry stage: one caster triangle with its
// neighbours (GL_TRIANGLES_ADJACENCY) -> one penumbra wedge per silhouette
// edge of the light's centre, bounding the points from which the edge can
// hide part of the light; the fragment stage (coverage.frag) then computes
// how much of the light the edge hides.
//
// Edges and their orientation follow the side quads of volume/volume.geom
// exactly (so the per-sample counts continue the centre's winding number):
// closed rule (u_open 0): light-facing triangles, edges toward a
// non-light-facing neighbour, in the triangle's order; open rule (u_open 1):
// every triangle oriented toward the light (back-facing ones reversed), an
// edge where it is open or where the neighbour's facing differs (such an
// edge is emitted by both triangles: a fold counts twice, as two surfaces).
// Seen from the light, the occluder lies to the left of the oriented edge.
//
// The wedge's planes are those of soft/wedge.geom (Akenine-Moller &
// Assarsson 2002, conservative side planes tangent to the light sphere),
// emitted counter-clockwise seen from outside. The wedge is convex, so every
// eye ray that meets it enters it once and leaves it once. Two draws:
// u_inside_pass 0, every wedge, back faces culled, depth test LESS: one
// fragment per pixel where the wedge's entry lies in front of the G-buffer
// point (the point may lie inside; the infinite parts hidden behind the
// receivers cost nothing); u_inside_pass 1, only the wedges that contain
// the eye (u_eye; they have no entry), front faces culled, depth test
// GREATER: where the exit lies behind the point. The pass runs the second
// draw only for casters whose wedges may contain the eye.
//
// A directional light (u_light.w = 0) of angular radius theta is, seen from
// every point, the cone of half-angle theta around u_light.xyz: exactly the
// cone in which a sphere of radius sin(theta) at unit distance is seen. The
// planes below are written in homogeneous form (toward_light / from_light of
// common/light.glsl: the light's centre minus a point for a light at a
// position, the unit vector u_light.xyz at infinity) with u_radius = sin(theta)
// (the pass sets it), so one code path gives both: the front/back planes through
// the edge tangent to the cone, the side planes at the end points tangent
// to it; at w = 1 every expression is the sphere's, unchanged.
//
// No wedge where it is undefined: an edge whose line passes through the
// light sphere (directional: an edge direction within theta of the light's),
// an end inside the sphere, an edge along a light ray.
layout(triangles_adjacency) in;
layout(triangle_strip, max_vertices = 54) out;  // 3 wedges x (4 + 4 + 3 + 3 + 4)

uniform mat4 u_view_proj;   // world -> clip, infinite far plane
uniform float u_radius;     // light sphere radius, metres (> 0); directional: sin(angular radius)
uniform int u_open;         // 0: closed caster rule, 1: open caster rule
uniform int u_inside_pass;  // 0: every wedge; 1: only wedges containing the eye
uniform vec3 u_eye;         // the camera, world metres

in VS_OUT {
    vec3 world;
    flat int id;
    vec4 clip_near;
    vec4 clip_far;
} v[];

out WEDGE { flat vec3 e0; flat vec3 e1; } o;

// u_light (the light's centre), facing(), triangle_facing(), edge_open(), neighbour_facing()
#include "shadows/common/silhouette.glsl"
#include "shadows/common/wedge_clamp.glsl"

const float MARGIN = 1.001;  // keep clear of tangency to the sphere

vec3 edge0, edge1;
void put(vec4 p) { gl_Position = p; o.e0 = edge0; o.e1 = edge1; EmitVertex(); }
void tri(vec4 a, vec4 b, vec4 c) { put(a); put(b); put(c); EndPrimitive(); }
void quad(vec4 a, vec4 b, vec4 c, vec4 d) { put(a); put(b); put(d); put(c); EndPrimitive(); }

bool side_plane(vec3 e, vec3 t, out vec3 n, out vec3 a)
{
    a = from_light(u_light, e);  // directional: -u_light.xyz, dist 1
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

vec3 ray(vec3 n1, vec3 n2, vec3 away)
{
    vec3 r = normalize(cross(n1, n2));
    return dot(r, away) < 0.0 ? -r : r;
}

// The wedge of the oriented edge e0 -> e1.
void wedge(vec3 e0, vec3 e1)
{
    edge0 = e0;
    edge1 = e1;
    vec3 d = e1 - e0;
    float len = length(d);
    if (len <= 0.0)
        return;
    d /= len;
    vec3 m = toward_light(u_light, e0);  // directional: the unit direction toward the light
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
    bool eye_inside = dot(u_eye - e0, n_front) >= 0.0 && dot(u_eye - e0, n_back) >= 0.0
                      && dot(u_eye - e0, n0) >= 0.0 && dot(u_eye - e1, n1) >= 0.0;
    if (u_inside_pass == 1 && !eye_inside)
        return;
    vec4 E0 = u_view_proj * vec4(e0, 1.0);
    vec4 E1 = u_view_proj * vec4(e1, 1.0);
    vec3 f0 = ray(n_front, n0, a0), f1 = ray(n_front, n1, a1);
    vec3 b0 = ray(n_back, n0, a0), b1 = ray(n_back, n1, a1);
    // Clamped to u_clamp (common/wedge_clamp.glsl) only with the eye inside the plane too: then the eye ray
    // to a G-buffer point stays inside it, and meets the cut wedge in front of the point exactly where it
    // met the whole wedge there (one entry, one exit: the wedge stays convex).
    bool clamped = wedge_clamped(e0, e1, f0, b0, f1, b1) && dot(u_clamp.xyz, u_eye) + u_clamp.w > 0.0;
    vec4 F0 = wedge_far(u_view_proj, e0, f0, clamped);
    vec4 F1 = wedge_far(u_view_proj, e1, f1, clamped);
    vec4 B0 = wedge_far(u_view_proj, e0, b0, clamped);
    vec4 B1 = wedge_far(u_view_proj, e1, b1, clamped);
    if (dot(cross(d, f1), n_front) < 0.0) {
        quad(E0, E1, F1, F0);
        quad(E1, E0, B0, B1);
        tri(E0, F0, B0);
        tri(E1, B1, F1);
        quad(F0, F1, B1, B0);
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
    bool flip = !f;
    for (int k = 0; k < 3; ++k) {
        int p = 2 * k;
        int q = (2 * k + 2) % 6;
        if (edge_open(k) || (neighbour_facing(k) != f)) {
            if (!flip) wedge(v[p].world, v[q].world); else wedge(v[q].world, v[p].world);
        }
    }
}
