// Image based lighting lookups. The conventions are the contract of runtime/ibl.py
// (cube faces, roughness <-> mip) and of runtime.scene.Environment (what each map holds).

// Roughness <-> mip, shared with penumbra_core/ibl.py (roughness_for_mip / specular_lookup_lod):
// mip m of a `levels`-mip prefiltered specular cube holds perceptual roughness
// r_m = 1 - sqrt(1 - m / (levels - 1)), i.e. the shader samples lod = r (2 - r) (levels - 1)
// (the idea of Filament's perceptualRoughnessToLod): twice as many mips per unit of roughness
// near the mirror as the linear mapping, so a near-mirror is not blended with a much rougher
// level. Below r_1 (mip 1's roughness) the lookup follows the lobe's footprint instead: a lobe
// narrower than a mip-0 texel (alpha <= 1 / size, i.e. r <= r_t = sqrt(1 / size)) is exactly mip 0,
// and from r_t to r_1 the lod rises linearly from 0 to 1 (measured in docs/runtime.md: blending in
// the rougher mip spread a sun and window edges into a glow on smooth metals). `size` is the
// cube's mip-0 face size. Keep the two in step.
float specular_lod(float perceptual_roughness, int levels, float size)
{
    float r = clamp(perceptual_roughness, 0.0, 1.0);
    if (levels < 2)
        return 0.0;
    float r_1 = 1.0 - sqrt(1.0 - 1.0 / float(levels - 1));
    if (r >= r_1)
        return r * (2.0 - r) * float(levels - 1);
    float r_t = min(sqrt(1.0 / size), 0.75 * r_1);  // a ramp at least a quarter of r_1 wide on small cubes
    return clamp((r - r_t) / (r_1 - r_t), 0.0, 1.0);
}

// The direction to look the prefiltered cube up along. The split sum prefilters with n = v = r;
// away from normal incidence the real lobe leans from the mirror direction toward the normal
// (shadowing/masking and n.l), more so the rougher (Lagarde & de Rousiers 2014, "Moving Frostbite
// to PBR", section 4.9.3): r' = normalize(mix(n, r, s (sqrt(s) + alpha))), s = 1 - alpha.
vec3 specular_dominant_direction(vec3 n, vec3 r, float perceptual_roughness)
{
    float alpha = perceptual_roughness * perceptual_roughness;
    float s = 1.0 - alpha;
    return normalize(mix(n, r, s * (sqrt(s) + alpha)));
}

// Split-sum BRDF LUT: RG = (A, B) with specular directional albedo F0 * A + B;
// x = n.v, y = perceptual roughness, texel centres at (j + 0.5) / S (row 0 = roughness 0),
// sampled bilinearly with clamp to edge.
vec2 brdf_lut_lookup(sampler2D lut, float n_dot_v, float perceptual_roughness)
{
    return texture(lut, vec2(clamp(n_dot_v, 0.0, 1.0), clamp(perceptual_roughness, 0.0, 1.0))).rg;
}

// The LUT's moments (A_avg, B_avg) = 2 int (A, B)(mu) mu dmu per roughness row
// (penumbra_core.ibl.brdf_lut_moments): a 1 x S RG32F texture, row 0 = roughness 0, bilinear.
vec2 brdf_moments_lookup(sampler2D moments, float perceptual_roughness)
{
    return texture(moments, vec2(0.5, clamp(perceptual_roughness, 0.0, 1.0))).rg;
}

// Without an environment: the analytic fit of the same split-sum integral (Karis 2014,
// "Physically based shading on mobile", after Lazarov 2013) in place of the LUT.
vec2 brdf_approx(float n_dot_v, float perceptual_roughness)
{
    const vec4 c0 = vec4(-1.0, -0.0275, -0.572, 0.022);
    const vec4 c1 = vec4(1.0, 0.0425, 1.04, -0.04);
    vec4 r = perceptual_roughness * c0 + c1;
    float a004 = min(r.x * r.x, exp2(-9.28 * n_dot_v)) * r.x + r.y;
    return vec2(-1.04, 1.04) * a004 + r.zw;
}

// Diffuse irradiance cubes (bake/ibl/diffuse.py): cube k holds D_r(n) = int L(l) w_r(n.l) (n.l)+ dl / pi
// at perceptual roughness nodes[k] (ascending, 0 first, 1 last), w_r the BRDF's diffuse kernel
// (1 - e_d(mu)) / (1 - e_d_avg). The lighting interpolates D linearly in roughness between the two
// nodes around r: this is node k's weight. Keep MAX_DIFFUSE_CUBES in step with
// penumbra_core.ibl.MAX_DIFFUSE_CUBES.
const int MAX_DIFFUSE_CUBES = 6;

float diffuse_node_weight(int k, float perceptual_roughness, float nodes[MAX_DIFFUSE_CUBES], int count)
{
    if (k >= count)
        return 0.0;
    if (count == 1)
        return 1.0;
    float r = clamp(perceptual_roughness, 0.0, 1.0);
    float node = nodes[k];
    if (r >= node)
        return k == count - 1 ? 1.0 : max(0.0, 1.0 - (r - node) / (nodes[k + 1] - node));
    return k == 0 ? 1.0 : max(0.0, 1.0 - (node - r) / (node - nodes[k - 1]));
}
