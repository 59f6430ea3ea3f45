#version 450 core
// Irregular z-buffer, step 2 (geometry): conservative coverage of one caster
// triangle on each cube face it touches (gl_Layer = face).
// Input: the shadow volumes' GL_TRIANGLES_ADJACENCY stream; the triangle is
// the even slots. The triangle is clipped to the face's half-space
// ma >= u_near (Sutherland-Hodgman, <= 4 vertices), projected onto the face
// (texels), and its bounding box, widened to whole texels and clamped to the
// face, is emitted as one quad: every light texel the triangle touches (any
// part of it, not only its centre) gets one fragment. The fragment stage
// drops texels of the box that the triangle misses (2D edge test) and walks
// the lists of the others. The exact test is in the fragment stage, in 3D,
// from the flat outputs below.
// WALK_IN_GEOMETRY (the paper's variant, kept for the measurement): this
// stage loops over the box's texels and walks their lists itself, emitting nothing.
#include "shadows/common/cube.glsl"
#include "triangle.glsl"
#ifdef WALK_IN_GEOMETRY
#define IZB_READONLY
#include "izb.glsl"
#include "walk.glsl"
#endif

layout(triangles_adjacency) in;
layout(triangle_strip, max_vertices = 24) out;

uniform float u_near;   // metres: triangle parts closer than this to the light's face plane are ignored

in vec3 v_rel[];
flat out vec3 g_v[3];             // the triangle's vertices - light, world metres
flat out int g_face;

const float MARGIN = 1e-2;        // texels added to the box (float noise of the projection)

void face(int f, vec3 v[3])
{
    // Trivial reject: all three vertices beyond one side plane of the face's pyramid.
    vec3 sc = vec3(dot(v[0], FACE_U[f]), dot(v[1], FACE_U[f]), dot(v[2], FACE_U[f]));
    vec3 tc = vec3(dot(v[0], FACE_V[f]), dot(v[1], FACE_V[f]), dot(v[2], FACE_V[f]));
    vec3 ma = vec3(dot(v[0], FACE_A[f]), dot(v[1], FACE_A[f]), dot(v[2], FACE_A[f]));
    if (all(greaterThan(sc, ma)) || all(lessThan(sc, -ma)) || all(greaterThan(tc, ma)) || all(lessThan(tc, -ma)))
        return;
    float m[3];
    for (int k = 0; k < 3; ++k)
        m[k] = dot(v[k], FACE_A[f]) - u_near;
    if (m[0] < 0.0 && m[1] < 0.0 && m[2] < 0.0)
        return;
    // Clip against ma >= near; project; bounding box.
    vec2 lo = vec2(1e30), hi = vec2(-1e30);
    int count = 0;
    for (int k = 0; k < 3; ++k) {
        int j = (k + 1) % 3;
        if (m[k] >= 0.0) {
            vec2 q = project(f, v[k]);
            lo = min(lo, q); hi = max(hi, q); ++count;
        }
        if ((m[k] >= 0.0) != (m[j] >= 0.0)) {
            vec3 x = mix(v[k], v[j], m[k] / (m[k] - m[j]));
            vec2 q = project(f, x);
            lo = min(lo, q); hi = max(hi, q);
        }
    }
    vec2 r = vec2(float(LIGHT_RES));
    lo = clamp(floor(lo - MARGIN), vec2(0.0), r);
    hi = clamp(ceil(hi + MARGIN), vec2(0.0), r);
    if (lo.x >= hi.x || lo.y >= hi.y)
        return;

#ifdef WALK_IN_GEOMETRY
    vec3 edge[3];
    bool prefilter = triangle_edges(f, v, u_near, edge);
    for (int y = int(lo.y); y < int(hi.y); ++y)
        for (int x = int(lo.x); x < int(hi.x); ++x)
            if (!prefilter || touches(edge, vec2(x, y) + 0.5))
                walk_texel(f, ivec2(x, y), v);
    return;
#endif
    vec2 corner[4] = vec2[4](vec2(lo.x, lo.y), vec2(hi.x, lo.y), vec2(lo.x, hi.y), vec2(hi.x, hi.y));
    for (int k = 0; k < 4; ++k) {
        g_v = v;
        g_face = f;
        gl_Layer = f;
        gl_Position = vec4(corner[k] / r * 2.0 - 1.0, 0.0, 1.0);
        EmitVertex();
    }
    EndPrimitive();
}

void main()
{
    vec3 v[3] = vec3[3](v_rel[0], v_rel[2], v_rel[4]);
    vec3 n = cross(v[1] - v[0], v[2] - v[0]);
    if (n == vec3(0.0))
        return;
    for (int f = 0; f < 6; ++f)
        face(f, v);
}
