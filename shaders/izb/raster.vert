#version 450 core
// Irregular z-buffer, step 2 (vertex): caster vertices relative to the light.
uniform vec3 u_light;   // world metres
in vec3 in_position;
out vec3 v_rel;         // vertex - light, world metres

void main()
{
    v_rel = in_position - u_light;
    gl_Position = vec4(v_rel, 1.0);
}
