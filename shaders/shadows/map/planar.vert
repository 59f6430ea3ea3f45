#version 450 core
// Planar shadow maps (an orthographic cascade of a directional light, the perspective map of a
// spot): caster vertices in world metres, projected per layer by planar.geom.
in vec3 in_position;

out vec3 v_world;       // world metres
#ifdef ALPHA_TESTED
in vec2 in_uv;          // an alpha-tested caster's render mesh: the uvs of its alpha test
out vec2 v_uv;
#endif

void main()
{
    v_world = in_position;
#ifdef ALPHA_TESTED
    v_uv = in_uv;
#endif
    gl_Position = vec4(in_position, 1.0);
}
