#version 450 core
// Planar shadow maps, distance pass, geometry stage: one caster triangle from the
// GL_TRIANGLES_ADJACENCY stream (the triangle is the even slots, as in distance.geom),
// drawn into each used layer of the 2D array (one invocation per layer, gl_Layer = layer)
// with that layer's clip matrix (shadows/common/planar.glsl, u_layer_clip).
//   ORTHOGRAPHIC (a define): a directional light's cascades; clip z is 0, so nothing is
//     clipped along the light (casters behind the fitted box still cast) and every layer
//     stores the light-view depth dot(p, u_depth_axis.xyz) + u_depth_axis.w (metres).
//   otherwise: a spot's one perspective map (far plane at infinity, near plane at
//     clip w = u_near); it stores the distance |p - light| (metres), as the cube does.
// MAX_LAYERS (a define): the invocation count; invocations >= u_layers emit nothing.
// A triangle entirely outside a layer's frustum is skipped for that layer.
// ALPHA_TESTED: the input is an alpha-tested caster's render mesh (GL_TRIANGLES with uvs).
#ifdef ALPHA_TESTED
#define VERTEX(k) (k)
layout(triangles, invocations = MAX_LAYERS) in;
in vec2 v_uv[];
out vec2 g_uv;
#else
#define VERTEX(k) (2 * (k))
layout(triangles_adjacency, invocations = MAX_LAYERS) in;
#endif
layout(triangle_strip, max_vertices = 3) out;

uniform mat4 u_layer_clip[MAX_LAYERS];  // world -> clip of each layer
uniform int u_layers;                   // layers in use (1 .. MAX_LAYERS)
#ifdef ORTHOGRAPHIC
uniform vec4 u_depth_axis;              // light-view depth = dot(p, xyz) + w, metres along the light
out float g_value;                      // light-view depth, metres
#else
uniform vec3 u_light_position;          // world metres
uniform float u_near;                   // metres: near plane (clip w)
out vec3 g_rel;                         // point - light, world metres (interpolated perspective-correctly)
#endif

in vec3 v_world[];

void main()
{
    int layer = gl_InvocationID;
    if (layer >= u_layers)
        return;
    vec4 c[3];
    for (int k = 0; k < 3; ++k)
        c[k] = u_layer_clip[layer] * vec4(v_world[VERTEX(k)], 1.0);
    if ((c[0].x > c[0].w && c[1].x > c[1].w && c[2].x > c[2].w) ||
        (c[0].x < -c[0].w && c[1].x < -c[1].w && c[2].x < -c[2].w) ||
        (c[0].y > c[0].w && c[1].y > c[1].w && c[2].y > c[2].w) ||
        (c[0].y < -c[0].w && c[1].y < -c[1].w && c[2].y < -c[2].w))
        return;
#ifndef ORTHOGRAPHIC
    if (c[0].w < u_near && c[1].w < u_near && c[2].w < u_near)
        return;
#endif
    for (int k = 0; k < 3; ++k) {
        gl_Layer = layer;
#ifdef ORTHOGRAPHIC
        g_value = dot(v_world[VERTEX(k)], u_depth_axis.xyz) + u_depth_axis.w;
#else
        g_rel = v_world[VERTEX(k)] - u_light_position;
#endif
#ifdef ALPHA_TESTED
        g_uv = v_uv[k];
#endif
        gl_Position = c[k];
        EmitVertex();
    }
    EndPrimitive();
}
