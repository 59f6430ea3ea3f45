#version 450 core
// Penumbra wedges counted in a float target (additive blending, depth test
// GREATER = a face behind the G-buffer point, the z-fail count; no culling):
// back faces +1, front faces -1. The count of the wedges around a point is
// exact up to 2^24 (the 8-bit stencil wrapped at 256: the demo's sculpture
// reaches 253 overlapping wedges).
layout(location = 0) out float out_count;

void main()
{
    out_count = gl_FrontFacing ? -1.0 : 1.0;
}
