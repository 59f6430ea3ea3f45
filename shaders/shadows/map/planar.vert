#version 450 core
// Planar shadow maps (an orthographic cascade of a directional light, the perspective map of a
// spot): caster vertices in world metres, projected per layer by planar.geom.
in vec3 in_position;

out vec3 v_world;       // world metres

void main()
{
    v_world = in_position;
    gl_Position = vec4(in_position, 1.0);
}
