#version 450 core
// Irregular z-buffer, step 2 (geometry): conservative coverage of one caster
// triangle on each cube face it touches (gl_Layer = face); IZB_SPOT: on the one
// face over a spot's cone (faces.glsl).
// Input: the shadow volumes' GL_TRIANGLES_ADJACENCY stream; the triangle is
// the even slots. The triangle is clipped to the face's half-space
// ma >= u_near (Sutherland-Hodgman, <= 4 vertices), projected onto the face
// (texels), and its bounding box, widened to whole texels and clamped to the
// face, is emitted as one quad: every light texel the triangle touches (any
// part of it, not only its centre) gets one fragment. The fragment stage
// drops texels of the box that the triangle misses (2D edge test) and walks
// the lists of the others. The exact test is in the fragment stage, in 3D,
// from the flat outputs below.
// IZB_ORTHO (a directional light): the vertices are world points (u_light = 0
// in the vertex stage), there is one layer, the orthographic grid fitted to
// the receivers (ortho.glsl): the triangle is projected with w = 1, nothing is
// clipped (casters at any depth along the light count; only the box is
// clamped to the grid).
// WALK_IN_GEOMETRY (the paper's variant, kept for the measurement): this
// stage loops over the box's texels and walks their lists itself, emitting nothing.
#include "shadows/common/cube.glsl"
#ifdef IZB_ORTHO
#include "ortho.glsl"
#endif
#include "faces.glsl"
#include "triangle.glsl"
#ifdef WALK_IN_GEOMETRY
#define IZB_READONLY
#include "izb.glsl"
#include "walk.glsl"
#endif

// ALPHA_TESTED: the input is an alpha-tested caster's render mesh (GL_TRIANGLES with uvs); the
// vertex uvs go on to the walk (g_uv; walk_uv in the geometry-stage walk).
#ifdef ALPHA_TESTED
#define VERTEX(k) (k)
layout(triangles) in;
in vec2 v_uv[];
flat out vec2 g_uv[3];
#else
#define VERTEX(k) (2 * (k))
layout(triangles_adjacency) in;
#endif
layout(triangle_strip, max_vertices = 24) out;

in vec3 v_rel[];
flat out vec3 g_v[3];             // the triangle's vertices - light (IZB_ORTHO: world), metres
flat out int g_face;

const float MARGIN = 1e-2;        // texels added to the box (float noise of the projection)

// The texel box [lo, hi) (light-screen texels of layer f, before widening) of the triangle v:
// walked here (WALK_IN_GEOMETRY) or emitted as one quad.
void emit_box(int f, vec3 v[3], vec2 lo, vec2 hi)
{
    vec2 r = vec2(float(LIGHT_RES));
    lo = clamp(floor(lo - MARGIN), vec2(0.0), r);
    hi = clamp(ceil(hi + MARGIN), vec2(0.0), r);
    if (lo.x >= hi.x || lo.y >= hi.y)
        return;

#ifdef WALK_IN_GEOMETRY
    vec3 edge[3];
    bool prefilter = screen_edges(f, v, edge);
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
#ifdef ALPHA_TESTED
        g_uv = vec2[3](v_uv[0], v_uv[1], v_uv[2]);
#endif
        gl_Layer = f;
        gl_Position = vec4(corner[k] / r * 2.0 - 1.0, 0.0, 1.0);
        EmitVertex();
    }
    EndPrimitive();
}

#ifndef IZB_ORTHO
#ifndef IZB_FACES
#ifdef IZB_SPOT
#define IZB_FACES 1
#else
#define IZB_FACES 6
#endif
#endif
void face(int f, vec3 v[3])
{
    // Trivial reject: all three vertices beyond one side plane of the face's pyramid.
    vec3 sc = vec3(dot(v[0], face_u(f)), dot(v[1], face_u(f)), dot(v[2], face_u(f)));
    vec3 tc = vec3(dot(v[0], face_v(f)), dot(v[1], face_v(f)), dot(v[2], face_v(f)));
    vec3 ma = vec3(dot(v[0], face_a(f)), dot(v[1], face_a(f)), dot(v[2], face_a(f)));
    if (all(greaterThan(sc, ma)) || all(lessThan(sc, -ma)) || all(greaterThan(tc, ma)) || all(lessThan(tc, -ma)))
        return;
    float m[3];
    for (int k = 0; k < 3; ++k)
        m[k] = dot(v[k], face_a(f)) - u_near;
    if (m[0] < 0.0 && m[1] < 0.0 && m[2] < 0.0)
        return;
    // Clip against ma >= near; project; bounding box.
    vec2 lo = vec2(1e30), hi = vec2(-1e30);
    for (int k = 0; k < 3; ++k) {
        int j = (k + 1) % 3;
        if (m[k] >= 0.0) {
            vec2 q = project(f, v[k]);
            lo = min(lo, q); hi = max(hi, q);
        }
        if ((m[k] >= 0.0) != (m[j] >= 0.0)) {
            vec3 x = mix(v[k], v[j], m[k] / (m[k] - m[j]));
            vec2 q = project(f, x);
            lo = min(lo, q); hi = max(hi, q);
        }
    }
    emit_box(f, v, lo, hi);
}
#endif

void main()
{
    vec3 v[3] = vec3[3](v_rel[VERTEX(0)], v_rel[VERTEX(1)], v_rel[VERTEX(2)]);
#if defined(ALPHA_TESTED) && defined(WALK_IN_GEOMETRY)
    walk_uv = vec2[3](v_uv[0], v_uv[1], v_uv[2]);
#endif
    vec3 n = cross(v[1] - v[0], v[2] - v[0]);
    if (n == vec3(0.0))
        return;
#ifdef IZB_ORTHO
    vec2 origin, scale;
    if (!ortho_grid(origin, scale))
        return;   // no receiver
    vec2 q0 = ortho_project(v[0], origin, scale), q1 = ortho_project(v[1], origin, scale),
         q2 = ortho_project(v[2], origin, scale);
    emit_box(0, v, min(q0, min(q1, q2)), max(q0, max(q1, q2)));
#else
    for (int f = 0; f < IZB_FACES; ++f)
        face(f, v);
#endif
}
