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
//
// The bright part. The runtime splits the skybox (runtime/gpu_environment.py) into a low-dynamic-range
// remainder (`radiance`) and two bright tiers, each the excess above a threshold (tier 0: a sun; tier 1:
// the rest of what is brighter than 4x the mean, e.g. windows). Each tier is kept twice: as a cube chain
// (remainder + both tiers' chains = the skybox's chain) and as a list of texels (direction, solid angle,
// mean excess radiance) at the finest mip where it has at most 512 non-zero texels, each at the
// power-weighted centroid of its excess. Sampled, the 1.2 degree sun of radiance 3000 and the window
// edges are what N fixed samples alias; as a list they are summed exactly,
//   bright = sum_b dL_b f_ss(v, l_b) n.l_b omega_b,   f_ss n.l = D(h) V(v, l) F(v.h) n.l,
// once the lobe is about a texel wide (it is a quadrature at their centroids). Narrower lobes sample the
// tier's cube with the remainder as before (a mirror-like lobe needs the texels' bilinear shape, not
// their centroids); bright_list_weight blends the two.
//
// The multiple-scattering lobe (brdf.glsl: F_ms (1 - E(n.v)) (1 - E(n.l)) / (pi (1 - E_avg))) is
// integrated the same way rather than taken from the irradiance cube, whose kernel is the cosine alone:
// M = max(1, N / 4) cosine-distributed Hammersley samples of the remainder (and of the tiers' cubes where
// their lists do not apply) with the weights 1 - E(n.l_k), as a ratio again, plus the lists through
// (1 - E(n.l_b)) n.l_b omega_b / (pi (1 - E_avg)) (importance_sampled_multiple, bright_texel_specular),
// so that the estimate tends to the path tracer's BRDF as N grows.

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

// The weight in [0, 1] of a bright list (and 1 - it of its tier's cube) for a lobe of this roughness and a
// list of W^2-face texels: 0 while the lobe (about 2 alpha radians across in l) spans under half a texel
// (2 / W radians each), 1 from one texel on. Measured (docs/runtime.md): from 1 to 2 texels the
// roughness-0.2 metal of the reference grid (1.3 of the windows' texels) was 8.1 % at 64 samples, from
// 0.5 to 1 2.9 %: the list at its centroids is the better quadrature as soon as the lobe is about a texel
// wide, the fixed samples of a narrow lobe alias the windows' edges; from 0.25 to 0.5 measures the same.
float bright_list_weight(float perceptual_roughness, float width)
{
    return smoothstep(0.5, 1.0, ggx_alpha(perceptual_roughness) * width);
}

// The single-scattering specular reflected from the bright list: sum_b dL_b D V F n.l omega_b (above),
// linear radiance without the environment intensity (the BRDF applied: not to be multiplied by
// F0 A + B). list: texel k at column k, row 0 (direction xyz, solid angle sr), row 1 (excess rgb).
// With_multiple, multiple (accumulated): sum_b dL_b (1 - E(n.l_b)) n.l_b omega_b, the list through the
// multiple-scattering lobe's l-half (E from the split-sum LUT at (n.l_b, roughness)), not yet divided by
// pi (1 - E_avg).
vec3 bright_texel_specular(sampler2D list, int count, vec3 n, vec3 v, float perceptual_roughness, vec3 f0,
                           bool with_multiple, sampler2D lut, inout vec3 multiple)
{
    float alpha = ggx_alpha(perceptual_roughness);
    float n_dot_v = max(dot(n, v), MIN_N_DOT_V);
    vec3 sum = vec3(0.0);
    for (int k = 0; k < count; ++k) {
        vec4 texel = texelFetch(list, ivec2(k, 0), 0);
        vec3 l = texel.xyz;
        float n_dot_l = dot(n, l);
        if (n_dot_l <= 0.0)
            continue;
        vec3 excess = texelFetch(list, ivec2(k, 1), 0).rgb;
        vec3 h = normalize(v + l);
        float d = d_ggx(n, h, max(dot(n, h), 0.0), alpha);
        float vis = v_smith_ggx_correlated(n_dot_v, n_dot_l, alpha);
        sum += excess * (d * vis * n_dot_l * texel.w) * f_schlick(f0, dot(v, h));
        if (with_multiple) {
            vec2 ab_l = brdf_lut_lookup(lut, n_dot_l, perceptual_roughness);
            multiple += excess * ((1.0 - ab_l.x - ab_l.y) * n_dot_l * texel.w);
        }
    }
    return sum;
}

// The lod of a sample of solid angle omega_s (sr) along unit world direction l in a box chain of W^2-face
// mip 0 (width) and max_lod + 1 levels: 0.5 log2(omega_s / omega_p) + lod_bias, clamped, omega_p = 4 m^3 / W^2
// the mip-0 texel's solid angle along l (m = max |l_i|).
float sample_lod(vec3 l, float omega_s, float width, float max_lod, float lod_bias)
{
    vec3 a = abs(l);
    float m = max(a.x, max(a.y, a.z));
    float omega_p = 4.0 * m * m * m / (width * width);
    return clamp(0.5 * log2(omega_s / omega_p) + lod_bias, 0.0, max_lod);
}

// The remainder's radiance along l at lod, plus each bright tier's cube with its weight (1 - its list's).
vec3 sampled_radiance(samplerCube radiance, samplerCube radiance_bright_0, float bright_weight_0,
                      samplerCube radiance_bright_1, float bright_weight_1, vec3 l, float lod)
{
    vec3 l_radiance = textureLod(radiance, l, lod).rgb;
    if (bright_weight_0 > 0.0)
        l_radiance += bright_weight_0 * textureLod(radiance_bright_0, l, lod).rgb;
    if (bright_weight_1 > 0.0)
        l_radiance += bright_weight_1 * textureLod(radiance_bright_1, l, lod).rgb;
    return l_radiance;
}

// The environment through the multiple-scattering lobe's l-half (docs/runtime.md, "The BRDF"):
//   int L(l) (1 - E(n.l)) (n.l)+ dl / (pi (1 - E_avg))
// estimated from `samples` cosine-distributed Hammersley directions (pdf n.l / pi) of the remainder's box
// chain plus each tier's cube with its weight (where its list does not take its place), each at the lod of
// its pdf's solid angle, as the ratio sum L w / sum w, w = 1 - E(n.l_k) (E from the LUT; sum w / samples
// tends to 1 - E_avg): a uniform environment gives exactly L. Linear radiance without the environment
// intensity, to be multiplied by F_ms (1 - E(n.v)).
vec3 importance_sampled_multiple(samplerCube radiance, samplerCube radiance_bright_0, float bright_weight_0,
                                 samplerCube radiance_bright_1, float bright_weight_1, int levels,
                                 sampler2D lut, vec3 n, float perceptual_roughness, int samples, float lod_bias)
{
    vec3 t, b;
    tangent_frame(n, t, b);
    float width = float(textureSize(radiance, 0).x);
    float max_lod = float(levels - 1);
    vec3 sum = vec3(0.0);
    float weight_sum = 0.0;
    for (int k = 0; k < samples; ++k) {
        vec2 u = vec2((float(k) + 0.5) / float(samples), radical_inverse(uint(k)));
        float r = sqrt(u.x);
        float phi = 2.0 * PI * u.y;
        float n_dot_l = sqrt(max(1.0 - u.x, 0.0));
        vec3 l_world = (r * cos(phi)) * t + (r * sin(phi)) * b + n_dot_l * n;
        float lod = sample_lod(l_world, PI / (float(samples) * max(n_dot_l, 1e-4)), width, max_lod, lod_bias);
        vec3 l_radiance = sampled_radiance(radiance, radiance_bright_0, bright_weight_0, radiance_bright_1,
                                           bright_weight_1, l_world, lod);
        vec2 ab_l = brdf_lut_lookup(lut, n_dot_l, perceptual_roughness);
        float w = max(1.0 - ab_l.x - ab_l.y, 0.0);
        sum += w * l_radiance;
        weight_sum += w;
    }
    return weight_sum > 0.0 ? sum / weight_sum : textureLod(radiance, n, max_lod).rgb;
}

// The GGX-weighted mean radiance of the environment around v's reflection: sum L w / sum w as
// above. radiance: the box-filtered cube of the remainder (mip 0 = W^2 faces, `levels` mips down to
// 1^2), radiance_bright that of the excess, looked up with weight bright_weight (1 - the list's);
// n, v unit world vectors (v towards the eye); f0 the Schlick F0 (used only when fresnel_weights);
// lod_bias the +1 of Krivanek & Colbert. Linear radiance, without the environment intensity.
vec3 importance_sampled_radiance(samplerCube radiance, samplerCube radiance_bright_0, float bright_weight_0,
                                 samplerCube radiance_bright_1, float bright_weight_1, int levels,
                                 vec3 n, vec3 v, float perceptual_roughness, vec3 f0, int samples,
                                 bool fresnel_weights, float lod_bias)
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
        float lod = sample_lod(l_world, 1.0 / (float(samples) * pdf), width, max_lod, lod_bias);
        // G2 / G1(v) of the height-correlated Smith: (1 + Lambda_v) / (1 + Lambda_v + Lambda_l)
        float g = (1.0 + lambda_v) / (1.0 + lambda_v + smith_lambda_ggx(l.z, alpha));
        vec3 w = fresnel_weights ? g * f_schlick(f0, dot(v_local, h)) : vec3(g);
        // the remainder, plus each bright tier's cube where its list does not take its place
        vec3 l_radiance = sampled_radiance(radiance, radiance_bright_0, bright_weight_0, radiance_bright_1,
                                           bright_weight_1, l_world, lod);
        sum += w * l_radiance;
        weight_sum += w;
    }
    if (weight_sum.x > 0.0 && weight_sum.y > 0.0 && weight_sum.z > 0.0)
        return sum / weight_sum;
    // no sample above the horizon (a normal facing away at a silhouette): the mirror direction at
    // the lobe's width
    float lod = clamp(log2(alpha * width) + lod_bias, 0.0, max_lod);
    return sampled_radiance(radiance, radiance_bright_0, bright_weight_0, radiance_bright_1, bright_weight_1,
                            reflect(-v, n), lod);
}
