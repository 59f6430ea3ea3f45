#version 450 core
// Caster vertices (world metres) relative to the light, for the geometry
// stages that project them onto the cube faces around the light: the shadow
// map's distance pass (map/distance.geom) and the irregular z-buffer's
// rasterization (izb/raster.geom). INSTANCED: object-space vertices, placed in
// the world by the instance's row (common/instances.glsl) before anything else.
uniform vec3 u_light;   // point light (a sphere light's centre), world metres

in vec3 in_position;    // world metres (INSTANCED: object metres)

out vec3 v_rel;         // vertex - light, world metres
#ifdef ALPHA_TESTED
// An alpha-tested caster (its render mesh, GL_TRIANGLES): the uvs of its alpha test.
in vec2 in_uv;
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
    v_rel = position - u_light;
#ifdef ALPHA_TESTED
    v_uv = in_uv;
#endif
    gl_Position = vec4(v_rel, 1.0);
}
