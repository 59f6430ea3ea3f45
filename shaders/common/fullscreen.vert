#version 450 core
// One triangle covering the viewport; no vertex buffers (draw 3 vertices). With FULLSCREEN_DEPTH
// defined, at window depth u_depth (default depth range; else at 0.5).
#ifdef FULLSCREEN_DEPTH
uniform float u_depth;
#endif
void main()
{
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
#ifdef FULLSCREEN_DEPTH
    gl_Position = vec4(p * 2.0 - 1.0, 2.0 * u_depth - 1.0, 1.0);
#else
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
#endif
}
