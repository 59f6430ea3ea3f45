#version 450 core
// G-buffer: render meshes are already in world space (no model matrix).
uniform mat4 u_view_proj;   // world -> clip, infinite far plane

in vec3 in_position;        // world metres
in vec3 in_normal;          // world, unit
in vec4 in_tangent;         // world xyz unit, w = bitangent sign
in vec2 in_uv;

out VS_OUT {
    vec3 world;
    vec3 normal;
    vec4 tangent;
    vec2 uv;
} o;

void main()
{
    o.world = in_position;
    o.normal = in_normal;
    o.tangent = in_tangent;
    o.uv = in_uv;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
