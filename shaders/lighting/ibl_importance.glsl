// Filtered importance sampling of the environment specular (Krivanek & Colbert 2008, GPU Gems 3
// ch. 20), the alternative to the split sum's prefiltered cube (docs/runtime.md, "Filtered
// importance sampling"). Needs brdf.glsl (PI, d_ggx, f_schlick) included before it.
//
// Per pixel N fixed samples, the same Hammersley set x_k = ((k + 0.5) / N, radical_inverse(k))
// everywhere (no per-pixel noise): h_k from the GGX distribution of visible normals for v
// (Heitz 2018, alpha = roughness^2), l_k = reflect(-v, h_k), looked up in the box-filtered
// radiance cube at
//   lod_k = 0.5 log2(Omega_s / Omega_p) + bias,  Omega_s = 1 / (N pdf(l_k)),
//   pdf(l) = G1(v) D(h) / (4 n.v)                 (the VNDF's, through the reflection)
//   Omega_p = 4 m^3 / W^2                         mip-0 texel solid angle at l (m = max |l_i|,
//                                                  the cube's distortion; 4 pi / (6 W^2) on average)
// clamped to the chain. Ratio estimator: the integral's shape from the samples, its albedo from
// the LUT, so a uniform environment gives exactly L:
//   radiance = sum_k L(l_k) w_k / sum_k w_k,   w_k = G2(v, l_k) / G1(v) [x F(v.h_k)], n.l_k > 0
// (f n.l / pdf = F G2 / G1 for VNDF samples; with fresnel_weights the weights are per channel).

// Radical inverse base 2 of i (Van der Corput), in [0, 1).
float radical_inverse(uint i)
{
    return float(bitfieldReverse(i)) * 2.3283064365386963e-10;  // / 2^32
}

// Smith Lambda of GGX for a direction at cosine mu to the normal.
float smith_lambda_ggx(float mu, float alpha)
{
    float mu2 = max(mu * mu, 1e-8);
    return 0.5 * (-1.0 + sqrt(1.0 + alpha * alpha * (1.0 - mu2) / mu2));
}

// A GGX visible normal for unit v_local (tangent space, +Z the normal, v_local.z > 0) from u in
// [0, 1)^2 (Heitz 2018, "Sampling the GGX distribution of visible normals", listing 1).
vec3 sample_ggx_vndf(vec3 v_local, float alpha, vec2 u)
{
    vec3 vh = normalize(vec3(alpha * v_local.xy, v_local.z));
    float lensq = dot(vh.xy, vh.xy);
    vec3 t1 = lensq > 0.0 ? vec3(-vh.y, vh.x, 0.0) * inversesqrt(lensq) : vec3(1.0, 0.0, 0.0);
    vec3 t2 = cross(vh, t1);
    float r = sqrt(u.x);
    float phi = 2.0 * PI * u.y;
    float p1 = r * cos(phi);
    float p2 = r * sin(phi);
    float s = 0.5 * (1.0 + vh.z);
    p2 = (1.0 - s) * sqrt(max(1.0 - p1 * p1, 0.0)) + s * p2;
    vec3 nh = p1 * t1 + p2 * t2 + sqrt(max(1.0 - p1 * p1 - p2 * p2, 0.0)) * vh;
    return normalize(vec3(alpha * nh.xy, max(nh.z, 0.0)));
}

// Orthonormal (t, b) completing unit n (Duff et al. 2017, "Building an orthonormal basis, revisited").
void tangent_frame(vec3 n, out vec3 t, out vec3 b)
{
    float sign_z = n.z >= 0.0 ? 1.0 : -1.0;
    float a = -1.0 / (sign_z + n.z);
    float c = n.x * n.y * a;
    t = vec3(1.0 + sign_z * n.x * n.x * a, sign_z * c, -sign_z * n.x);
    b = vec3(c, sign_z + n.y * n.y * a, -n.y);
}

// The GGX-weighted mean radiance of the environment around v's reflection: sum L w / sum w as
// above. radiance: the box-filtered cube (mip 0 = W^2 faces, `levels` mips down to 1^2); n, v unit
// world vectors (v towards the eye); f0 the Schlick F0 (used only when fresnel_weights);
// lod_bias the +1 of Krivanek & Colbert. Linear radiance, without the environment intensity.
vec3 importance_sampled_radiance(samplerCube radiance, int levels, vec3 n, vec3 v, float perceptual_roughness,
                                 vec3 f0, int samples, bool fresnel_weights, float lod_bias)
{
    float alpha = ggx_alpha(perceptual_roughness);
    vec3 t, b;
    tangent_frame(n, t, b);
    vec3 v_local = normalize(vec3(dot(v, t), dot(v, b), max(dot(v, n), MIN_N_DOT_V)));
    float n_dot_v = v_local.z;
    float lambda_v = smith_lambda_ggx(n_dot_v, alpha);
    float g1_v = 1.0 / (1.0 + lambda_v);
    float width = float(textureSize(radiance, 0).x);
    float max_lod = float(levels - 1);
    const vec3 up = vec3(0.0, 0.0, 1.0);
    vec3 sum = vec3(0.0);
    vec3 weight_sum = vec3(0.0);
    for (int k = 0; k < samples; ++k) {
        vec2 u = vec2((float(k) + 0.5) / float(samples), radical_inverse(uint(k)));
        vec3 h = sample_ggx_vndf(v_local, alpha, u);
        vec3 l = reflect(-v_local, h);
        if (l.z <= 0.0)
            continue;
        float n_dot_h = h.z;
        float pdf = g1_v * d_ggx(up, h, n_dot_h, alpha) / (4.0 * n_dot_v);
        vec3 l_world = l.x * t + l.y * b + l.z * n;
        vec3 a = abs(l_world);
        float m = max(a.x, max(a.y, a.z));
        float omega_p = 4.0 * m * m * m / (width * width);
        float omega_s = 1.0 / (float(samples) * pdf);
        float lod = clamp(0.5 * log2(omega_s / omega_p) + lod_bias, 0.0, max_lod);
        // G2 / G1(v) of the height-correlated Smith: (1 + Lambda_v) / (1 + Lambda_v + Lambda_l)
        float g = (1.0 + lambda_v) / (1.0 + lambda_v + smith_lambda_ggx(l.z, alpha));
        vec3 w = fresnel_weights ? g * f_schlick(f0, dot(v_local, h)) : vec3(g);
        sum += w * textureLod(radiance, l_world, lod).rgb;
        weight_sum += w;
    }
    if (weight_sum.x > 0.0 && weight_sum.y > 0.0 && weight_sum.z > 0.0)
        return sum / weight_sum;
    // no sample above the horizon (a normal facing away at a silhouette): the mirror direction at
    // the lobe's width
    return textureLod(radiance, reflect(-v, n), clamp(log2(alpha * width) + lod_bias, 0.0, max_lod)).rgb;
}
