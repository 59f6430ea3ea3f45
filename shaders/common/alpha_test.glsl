// The alpha test of an alpha-tested caster (a MASK or BLEND material) in the shadow passes
// (docs/hard-shadows.md, "Cut-outs"): the same coverage the G-buffer tests, u_base_alpha x the
// base colour map's alpha at level 0, bilinear (textureLod: no derivatives, so any stage may
// call it); a point is cut out (lets the light through) where the coverage < u_alpha_cutoff.
uniform sampler2D u_alpha_map;  // the material's base colour map (alpha channel)
uniform int u_has_alpha_map;
uniform float u_base_alpha;     // the base colour factor's alpha
uniform float u_alpha_cutoff;   // MASK: alpha_cutoff; BLEND: 0.5 (records.BLEND_SHADOW_CUTOFF)

bool alpha_cut_out(vec2 uv)
{
    float coverage = u_base_alpha;
    if (u_has_alpha_map != 0)
        coverage *= textureLod(u_alpha_map, uv, 0.0).a;
    return coverage < u_alpha_cutoff;
}
