#version 450 core
// The second depth layer (docs/ssr.md, "Thickness"): render meshes are in world space.
uniform mat4 u_view_proj;   // world -> clip, infinite far plane
uniform mat4 u_view;        // world -> view

in vec3 in_position;        // world metres

out float v_depth;          // linear view depth, metres (positive in front)

void main()
{
    v_depth = -(u_view * vec4(in_position, 1.0)).z;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
