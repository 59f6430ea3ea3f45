#version 450 core
// Shadow volume, vertex stage: one caster vertex (world space, welded).
// Everything a vertex contributes to a volume is computed here, once per
// vertex, so the triangles sharing it (one geometry-shader invocation each)
// use bit-identical clip positions and the volume stays watertight.
uniform mat4 u_view_proj;   // world -> clip, infinite far plane
uniform vec4 u_light;       // homogeneous light (common/light.glsl): (position, 1) or (-direction, 0)
uniform float u_bias;       // metres: volumes start this far behind the caster, along light rays
uniform vec4 u_clamp;       // the plane (n, d), unit n, inside n.x + d >= 0, the volume ends at; (0, 0, 0, 0): at
                            // infinity (runtime/culling.py clamp_planes: every light ray through the caster heads
                            // out through it, the caster lies inside it)

in vec3 in_position;        // world metres (INSTANCED: object metres, placed by common/instances.glsl)

out VS_OUT {
    vec3 world;             // unmodified position: input of the facing test
    flat int id;            // the vertex's index: orders the facing test, detects open edges
    vec4 clip_near;         // the vertex pushed u_bias away from the light (caps and quad starts)
    vec4 clip_far;          // the vertex projected from the light to infinity (w = 0), or to u_clamp
} o;

#include "common/light.glsl"
#ifdef INSTANCED
#include "common/instances.glsl"
#endif

void main()
{
#ifdef INSTANCED
    // To world space first: the facing test and the extrusion below run on world positions as for a
    // world-space caster (instances keep orientation, det > 0, so the winding is unchanged).
    vec3 position = (instance_row().model * vec4(in_position, 1.0)).xyz;
#else
    vec3 position = in_position;
#endif
    // A directional light sends every vertex to the same point at infinity: the far cap is degenerate
    // and the side quads are triangles meeting there, which counts the same.
    vec3 to_vertex = from_light(u_light, position);
    vec3 dir = to_vertex / max(length(to_vertex), 1e-30);
    o.world = position;
    o.id = gl_VertexID;  // indexed draw: gl_VertexID is the index value
    // Moving a vertex along its light ray keeps the shadow it casts unchanged
    // (and the sign of every facing test): the bias only removes the slab
    // between the caster and the start of its volume, i.e. self-shadow acne.
    o.clip_near = u_view_proj * vec4(position + dir * u_bias, 1.0);
    // Clamped (Lloyd et al.'s CC shadow volumes): the vertex moved along its light ray onto the plane. Every
    // triangle's far points then lie on that one plane, so the far cap is the cut of the infinite volume there
    // and the volume stays closed; what it loses lies outside the plane, where no counted point is.
    float heading = dot(u_clamp.xyz, dir);
    if (heading < 0.0)
        o.clip_far = u_view_proj * vec4(position + dir * ((dot(u_clamp.xyz, position) + u_clamp.w) / -heading), 1.0);
    else
        o.clip_far = u_view_proj * vec4(to_vertex, 0.0);
    gl_Position = o.clip_near;
}
