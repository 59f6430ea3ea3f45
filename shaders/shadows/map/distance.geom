#version 450 core
// Shadow map, distance pass, geometry stage: one caster triangle, read from
// the shadow volumes' GL_TRIANGLES_ADJACENCY stream (v0, adj01, v1, adj12,
// v2, adj20: the triangle is the even slots, the same geometry as the
// volumes), drawn into each of the 6 cube faces (one invocation per face,
// gl_Layer = face) with the face's 90-degree projection (cube.glsl).
// A triangle entirely outside a face's frustum is skipped for that face.
// ALPHA_TESTED (a define): the input is an alpha-tested caster's render mesh (GL_TRIANGLES, with
// uvs, passed on for the fragment stage's alpha test).
#include "shadows/common/cube.glsl"

#ifdef ALPHA_TESTED
#define VERTEX(k) (k)
layout(triangles, invocations = 6) in;
in vec2 v_uv[];
out vec2 g_uv;
#else
#define VERTEX(k) (2 * (k))
layout(triangles_adjacency, invocations = 6) in;
#endif
layout(triangle_strip, max_vertices = 3) out;

uniform float u_near;   // metres: near plane of the face projections

in vec3 v_rel[];
out vec3 g_rel;         // point - light, world metres (interpolated perspective-correctly)

void main()
{
    int f = gl_InvocationID;
    vec4 c[3];
    for (int k = 0; k < 3; ++k)
        c[k] = cube_face_clip(f, v_rel[VERTEX(k)], u_near);
    // Trivial reject: all three vertices beyond one plane of the face frustum.
    if ((c[0].x > c[0].w && c[1].x > c[1].w && c[2].x > c[2].w) ||
        (c[0].x < -c[0].w && c[1].x < -c[1].w && c[2].x < -c[2].w) ||
        (c[0].y > c[0].w && c[1].y > c[1].w && c[2].y > c[2].w) ||
        (c[0].y < -c[0].w && c[1].y < -c[1].w && c[2].y < -c[2].w) ||
        (c[0].w < u_near && c[1].w < u_near && c[2].w < u_near))
        return;
    for (int k = 0; k < 3; ++k) {
        gl_Layer = f;
        g_rel = v_rel[VERTEX(k)];
#ifdef ALPHA_TESTED
        g_uv = v_uv[k];
#endif
        gl_Position = c[k];
        EmitVertex();
    }
    EndPrimitive();
}
