#version 450 core
// Copies a display-encoded image to the window, scaled to the viewport.
uniform sampler2D u_image;   // RGBA8 sRGB-encoded values
uniform vec2 u_viewport;     // pixels

layout(location = 0) out vec4 out_color;

void main()
{
    out_color = vec4(texture(u_image, gl_FragCoord.xy / u_viewport).rgb, 1.0);
}
