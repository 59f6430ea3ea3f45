#version 450 core
// Planar shadow maps (an orthographic cascade of a directional light, the perspective map of a
// spot): caster vertices in world metres, projected per layer by planar.geom. INSTANCED:
// object-space vertices, placed in the world by the instance's row (common/instances.glsl).
in vec3 in_position;    // world metres (INSTANCED: object metres)

out vec3 v_world;       // world metres
#ifdef ALPHA_TESTED
in vec2 in_uv;          // an alpha-tested caster's render mesh: the uvs of its alpha test
out vec2 v_uv;
#endif

#ifdef INSTANCED
#include "common/instances.glsl"
#endif

void main()
{
#ifdef INSTANCED
    vec3 position = (instance_row().model * vec4(in_position, 1.0)).xyz;
#else
    vec3 position = in_position;
#endif
    v_world = position;
#ifdef ALPHA_TESTED
    v_uv = in_uv;
#endif
    gl_Position = vec4(position, 1.0);
}
