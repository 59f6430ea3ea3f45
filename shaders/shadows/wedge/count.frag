#version 450 core
// Wedge method, step `volume`: the hard shadow volumes of the light's centre
// (volume/volume.vert + volume/volume.geom, the volume pass's geometry,
// bias and rules) counted with additive float blending instead of the 8-bit
// stencil, so the winding number cannot wrap. Drawn with the depth test
// GREATER (a face behind the G-buffer point: the z-fail count), no culling:
// back faces +1, front faces -1, as the stencil's INCR / DECR on depth fail.
//   RG32F: R += 0 (the wedges' coverage), G += the winding number w_c.
layout(location = 0) out vec2 out_coverage;

void main()
{
    out_coverage = vec2(0.0, gl_FrontFacing ? -1.0 : 1.0);
}
