#version 450 core
// The second depth layer (docs/ssr.md, "Thickness"): render meshes are in world space, or, with INSTANCED
// defined, in object space with one row of common/instances.glsl per instance (an instanced draw, placed
// as the G-buffer places them).
uniform mat4 u_view_proj;   // world -> clip, infinite far plane
uniform mat4 u_view;        // world -> view

in vec3 in_position;        // world (INSTANCED: object) metres
in vec3 in_normal;          // world (INSTANCED: object) unit normal, outward

out float v_depth;          // linear view depth, metres (positive in front)
out vec3 v_normal;          // world normal, outward (not normalised)
out vec3 v_world;           // world position, metres

#ifdef INSTANCED
#include "common/instances.glsl"
#endif

void main()
{
#ifdef INSTANCED
    InstanceRow row = instance_row();
    vec3 world = (row.model * vec4(in_position, 1.0)).xyz;
    v_normal = mat3(row.normal) * in_normal;
#else
    vec3 world = in_position;
    v_normal = in_normal;
#endif
    v_world = world;
    v_depth = -(u_view * vec4(world, 1.0)).z;
    gl_Position = u_view_proj * vec4(world, 1.0);
}
