// Image based lighting lookups. The conventions are the contract of runtime/ibl.py
// (cube faces, roughness <-> mip) and of runtime.scene.Environment (what each map holds).

// Roughness <-> mip, shared with runtime/ibl.py (roughness_for_mip / mip_for_roughness):
// mip m of a `levels`-mip prefiltered specular cube holds perceptual roughness m / (levels - 1),
// so the shader samples lod = roughness * (levels - 1). Keep the two in step.
float specular_lod(float perceptual_roughness, int levels)
{
    return clamp(perceptual_roughness, 0.0, 1.0) * float(levels - 1);
}

// Split-sum BRDF LUT: RG = (A, B) with specular directional albedo F0 * A + B;
// x = n.v, y = perceptual roughness, texel centres at (j + 0.5) / S (row 0 = roughness 0),
// sampled bilinearly with clamp to edge.
vec2 brdf_lut_lookup(sampler2D lut, float n_dot_v, float perceptual_roughness)
{
    return texture(lut, vec2(clamp(n_dot_v, 0.0, 1.0), clamp(perceptual_roughness, 0.0, 1.0))).rg;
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
