#version 450 core
// The second depth layer (docs/ssr.md, "Thickness"): per pixel, the nearest surface behind the
// visible one (the G-buffer's) along the eye ray: for a closed object its back, so the trace knows
// how far each visible surface extends behind itself. Fragments at or in front of the visible
// surface (within u_separation of it, relative) are discarded; the depth test keeps the nearest of
// the rest. Output: linear view depth in metres; the clear value 0 where nothing lies behind.
uniform sampler2D u_position;   // RGBA32F world xyz, a = covered
uniform mat4 u_view;
uniform float u_separation;     // fraction of the visible depth a surface behind must lie beyond

in float v_depth;
layout(location = 0) out float out_back;

void main()
{
    vec4 front = texelFetch(u_position, ivec2(gl_FragCoord.xy), 0);
    if (front.a < 0.5)
        discard;                                    // background: nothing visible to extend
    float front_depth = -(u_view * vec4(front.xyz, 1.0)).z;
    if (v_depth <= front_depth * (1.0 + u_separation))
        discard;                                    // the visible surface itself, or in front of it
    out_back = v_depth;
}
