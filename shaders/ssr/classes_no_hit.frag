#version 450 core
// After the traces (runtime/passes/ssr/classes.py, PixelClasses.split_half_no_hit): a CLASS_HALF pixel
// none of whose resolve window's rays hit anything becomes CLASS_HALF_NO_HIT, whose composite program
// does the split sum's lookup alone (the resolve's correction is exactly 0 there). Drawn at depth
// CLASS_HALF_NO_HIT with test GREATER and depth writes (the classes below it: MIRROR, GLOSSY, HALF); the
// pixels that stay as they are discard. The class is read from the pixel's own texel of the buffer the
// pass writes: one read and one write of each texel, by the same invocation (a feedback loop core GL
// 4.5 defines, section 9.3.1).
#include "ssr/classes.glsl"
#include "ssr/half_window.glsl"
uniform sampler2D u_classes;    // the frame's class buffer (depth, read without comparison)
uniform sampler2D u_half_hits;  // the half-resolution rays' hit mask with mips 0-2

void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    if (!is_class(texelFetch(u_classes, pixel, 0).r, CLASS_HALF) || half_window_hit(u_half_hits, half_window(pixel)))
        discard;
}
