#version 450 core
// The second depth layer (docs/ssr.md, "Thickness"): per pixel, where the visible surface's object ends
// behind it along the eye ray: the nearest surface behind the visible one (the G-buffer's) — for a closed
// object its back — so the trace knows how far each visible surface extends behind itself. Fragments at or
// in front of the visible surface (within u_separation of it, relative) are discarded; the depth test keeps
// the nearest of the rest. A back-facing one (its outward normal away from the eye) is the object's back:
// its depth. A front-facing one is another object's front: the visible object ended within the separation
// (the eye ray left it at once, near its silhouette, or it is a sheet), so its back is its front:
// the visible depth (1 + u_separation); at the same depth the back face wins (4 steps of the 24-bit depth
// buffer nearer). Output: linear view depth in metres; the clear value 0 where nothing lies behind.
uniform sampler2D u_position;   // RGBA32F world xyz, a = covered
uniform mat4 u_view;
uniform vec3 u_eye;             // world
uniform float u_separation;     // fraction of the visible depth a surface behind must lie beyond

in float v_depth;
in vec3 v_normal;
in vec3 v_world;
layout(location = 0) out float out_back;

void main()
{
    vec4 front = texelFetch(u_position, ivec2(gl_FragCoord.xy), 0);
    if (front.a < 0.5)
        discard;                                    // background: nothing visible to extend
    float front_depth = -(u_view * vec4(front.xyz, 1.0)).z;
    if (v_depth <= front_depth * (1.0 + u_separation))
        discard;                                    // the visible surface itself, or in front of it
    bool back_facing = dot(v_normal, v_world - u_eye) > 0.0;
    out_back = back_facing ? v_depth : front_depth * (1.0 + u_separation);
    // a back face wins the depth test against a front face at the same depth (a box's bottom on the floor)
    gl_FragDepth = back_facing ? gl_FragCoord.z - 4.0 / 16777216.0 : gl_FragCoord.z;
}
