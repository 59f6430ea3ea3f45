#version 450 core
// G-buffer: render meshes are in world space (no model matrix), or, with INSTANCED defined, in
// object space with one row of common/instances.glsl per instance (an instanced draw).
uniform mat4 u_view_proj;   // world -> clip, infinite far plane

in vec3 in_position;        // world (INSTANCED: object) metres
in vec3 in_normal;          // world (object), unit
in vec4 in_tangent;         // world (object) xyz unit, w = bitangent sign
in vec2 in_uv;

out VS_OUT {
    vec3 world;
    vec3 normal;
    vec4 tangent;
    vec2 uv;
} o;

#ifdef INSTANCED
#include "common/instances.glsl"
#endif

void main()
{
#ifdef INSTANCED
    // Instances share orientation (det > 0), so the tangent's handedness w is kept.
    InstanceRow row = instance_row();
    vec3 world = (row.model * vec4(in_position, 1.0)).xyz;
    vec3 n = mat3(row.normal) * in_normal;
    vec3 t = mat3(row.model) * in_tangent.xyz;
    o.normal = n / max(length(n), 1e-30);
    o.tangent = vec4(t / max(length(t), 1e-30), in_tangent.w);
#else
    vec3 world = in_position;
    o.normal = in_normal;
    o.tangent = in_tangent;
#endif
    o.world = world;
    o.uv = in_uv;
    gl_Position = u_view_proj * vec4(world, 1.0);
}
