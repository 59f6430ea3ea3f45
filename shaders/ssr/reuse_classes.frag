#version 450 core
// Reuse over frames, a settled frame (runtime/passes/ssr/reuse.py, FrameReuse.shortcut: the camera still where
// the history's stood for more than 2 periods, or since a frame without history): the class buffer, in place
// of the Hi-Z level-0 pass. The frames repeat themselves, so the pyramid the last frame built is this frame's,
// and so is each pixel's class before the reuse: the class index of the last key written (hiz_level0.frag's
// out_key; a settled frame writes none). A pixel of a class that sends rays takes the class's reused code
// where its phase is not this frame's (what hiz_level0.frag's history checks find there while the frames
// repeat); a pixel left of class CLASS_MIRROR sets u_flags' mirror flag, as there.
#include "ssr/classes.glsl"
#include "ssr/reuse.glsl"
layout(std430, binding = 0) buffer Flags { uint u_mirror_flag; };
uniform usampler2D u_prev_key;  // RGBA32UI the last keys written (ssr/reuse.glsl, key_class)
uniform int u_period;           // the reuse period N (frames)
uniform int u_phase;            // this frame's phase: the frame counter mod N

void main()
{
    ivec2 p = ivec2(gl_FragCoord.xy);
    uint index = key_class(texelFetch(u_prev_key, p, 0));
    float code = class_code(index);
    if (index != 0u && reuse_phase(p, index, u_period) != u_phase)
        code = reused_code(index);
    if (code == CLASS_MIRROR)
        u_mirror_flag = 1u;     // the same value from every writer: no atomics needed
    gl_FragDepth = code;
}
