#version 450 core
// Shadow map, distance pass, vertex stage: caster vertices (world metres)
// relative to the light; the geometry stage projects them onto the faces.
uniform vec3 u_light;   // point light, world metres

in vec3 in_position;

out vec3 v_rel;         // vertex - light, world metres

void main()
{
    v_rel = in_position - u_light;
    gl_Position = vec4(v_rel, 1.0);
}
