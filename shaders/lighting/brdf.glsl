// Cook-Torrance microfacet BRDF (metallic/roughness) with multiple-scattering energy compensation
// and a reciprocal, energy-conserving diffuse layer, shared by the lighting shaders.
// docs/runtime.md ("The BRDF") gives the formulas; tests/support/pbr_env.py evaluates the same ones in
// numpy and tests/support/path_tracer.py integrates them exactly.
//
//   alpha = max(roughness, MIN_PERCEPTUAL_ROUGHNESS)^2            (perceptual roughness squared)
//   D     = alpha^2 / (pi ((n.h)^2 (alpha^2 - 1) + 1)^2)              GGX / Trowbridge-Reitz
//   V     = 0.5 / (n.l sqrt((n.v)^2 (1 - alpha^2) + alpha^2)
//                + n.v sqrt((n.l)^2 (1 - alpha^2) + alpha^2))      height-correlated Smith
//                                                                     (Heitz 2014), = G / (4 n.l n.v)
//   F     = F0 + (1 - F0) (1 - v.h)^5,  F0 = mix(0.04, base colour, metallic)   Schlick
//   (A, B)(mu) = split-sum LUT at (mu, roughness); E(mu) = A + B (F0 = 1); A_avg, B_avg, E_avg
//         = their cosine-weighted means 2 int x mu dmu (the moments texture)
//   F_avg(F0) = F0 + (1 - F0)/21,  F_ms(F0) = F_avg^2 E_avg / (1 - F_avg (1 - E_avg))  (Kulla & Conty 2017)
//   metallic blends a dielectric (F0 = 0.04) and a metal (F0 = base colour) linearly (glTF):
//   F_ms  = mix(F_ms(0.04), F_ms(base colour), metallic)
//   e_d(mu) = 0.04 A(mu) + B(mu) + F_ms(0.04) (1 - E(mu))     the dielectric's specular albedo
//   e_d_avg = 0.04 A_avg + B_avg + F_ms(0.04) (1 - E_avg)
//   f     = D V F                                                     single scattering
//         + F_ms (1 - E(n.v)) (1 - E(n.l)) / (pi (1 - E_avg))         multiple scattering
//         + (1 - metallic) base colour / pi (1 - e_d(n.v)) (1 - e_d(n.l)) / (1 - e_d_avg)   diffuse
// Every term is reciprocal; a white (F0 = 1) metal and a white dielectric reflect exactly what they
// receive, from any direction, seen from any direction.

const float PI = 3.14159265358979;
// Below this the GGX lobe of a point light becomes a sub-pixel spike (and fp32 D overflows).
const float MIN_PERCEPTUAL_ROUGHNESS = 0.045;
const float MIN_N_DOT_V = 1e-4;  // interpolated normals may face slightly away at silhouettes

float ggx_alpha(float perceptual_roughness)
{
    float r = clamp(perceptual_roughness, MIN_PERCEPTUAL_ROUGHNESS, 1.0);
    return r * r;
}

// GGX NDF, written with |n x h|^2 = 1 - (n.h)^2 to avoid cancellation near n.h = 1.
float d_ggx(vec3 n, vec3 h, float n_dot_h, float alpha)
{
    vec3 nxh = cross(n, h);
    float a = n_dot_h * alpha;
    float k = alpha / (dot(nxh, nxh) + a * a);
    return k * k * (1.0 / PI);
}

float v_smith_ggx_correlated(float n_dot_v, float n_dot_l, float alpha)
{
    float a2 = alpha * alpha;
    float lambda_v = n_dot_l * sqrt(n_dot_v * n_dot_v * (1.0 - a2) + a2);
    float lambda_l = n_dot_v * sqrt(n_dot_l * n_dot_l * (1.0 - a2) + a2);
    return 0.5 / (lambda_v + lambda_l);
}

vec3 f_schlick(vec3 f0, float u)
{
    float f = pow(1.0 - clamp(u, 0.0, 1.0), 5.0);
    return f0 + (vec3(1.0) - f0) * f;
}

vec3 specular_f0(vec3 base_color, float metallic)
{
    return mix(vec3(0.04), base_color, metallic);
}

vec3 fresnel_average(vec3 f0)
{
    return f0 + (vec3(1.0) - f0) * (1.0 / 21.0);  // 2 int F(mu) mu dmu for Schlick
}

// The directional albedos the compensation and the diffuse split need, for one material:
// from the split-sum (A, B) at n.v (ab_v) and the moments (A_avg, B_avg) of the roughness.
struct Albedos {
    vec3 fss_ess;      // F0 A + B: the single-scattering specular albedo at n.v
    float e_v;         // E(n.v) = A + B (F0 = 1)
    float e_avg;       // E_avg
    vec3 f_ms;         // F_ms, the colour of the multiply scattered light
    float e_d;         // e_d(n.v): the dielectric layer's specular albedo
    float e_d_avg;
};

vec3 multiscatter_fresnel(vec3 f0, float e_avg)
{
    vec3 f_avg = fresnel_average(f0);
    return f_avg * f_avg * e_avg / (vec3(1.0) - f_avg * (1.0 - e_avg));
}

Albedos brdf_albedos(vec3 base_color, float metallic, vec2 ab_v, vec2 moments)
{
    Albedos a;
    vec3 f0 = specular_f0(base_color, metallic);
    a.fss_ess = f0 * ab_v.x + ab_v.y;
    a.e_v = ab_v.x + ab_v.y;
    a.e_avg = moments.x + moments.y;
    float f_ms_d = multiscatter_fresnel(vec3(0.04), a.e_avg).x;
    a.f_ms = mix(vec3(f_ms_d), multiscatter_fresnel(base_color, a.e_avg), metallic);
    a.e_d = 0.04 * ab_v.x + ab_v.y + f_ms_d * (1.0 - a.e_v);
    a.e_d_avg = 0.04 * moments.x + moments.y + f_ms_d * (1.0 - a.e_avg);
    return a;
}

// BRDF times n.l for one light direction l (unit), view direction v (unit, towards the eye);
// ab_l = split-sum (A, B) at (n.l, roughness), the rest as brdf_albedos.
vec3 cook_torrance_cos(vec3 n, vec3 v, vec3 l, vec3 base_color, float metallic, float roughness,
                       Albedos albedos, vec2 ab_l)
{
    float n_dot_l = dot(n, l);
    if (n_dot_l <= 0.0)
        return vec3(0.0);
    float n_dot_v = max(dot(n, v), MIN_N_DOT_V);
    vec3 h = normalize(v + l);
    float n_dot_h = clamp(dot(n, h), 0.0, 1.0);
    float v_dot_h = clamp(dot(v, h), 0.0, 1.0);
    float alpha = ggx_alpha(roughness);
    vec3 f0 = specular_f0(base_color, metallic);
    vec3 f = f_schlick(f0, v_dot_h);
    vec3 single = d_ggx(n, h, n_dot_h, alpha) * v_smith_ggx_correlated(n_dot_v, n_dot_l, alpha) * f;
    float e_l = ab_l.x + ab_l.y;
    vec3 multiple = albedos.f_ms * ((1.0 - albedos.e_v) * (1.0 - e_l) / (PI * max(1.0 - albedos.e_avg, 1e-4)));
    float f_ms_d = multiscatter_fresnel(vec3(0.04), albedos.e_avg).x;
    float e_d_l = 0.04 * ab_l.x + ab_l.y + f_ms_d * (1.0 - e_l);
    vec3 diffuse = (1.0 - metallic) * base_color
                 * ((1.0 / PI) * (1.0 - albedos.e_d) * (1.0 - e_d_l) / max(1.0 - albedos.e_d_avg, 1e-4));
    return (single + multiple + diffuse) * n_dot_l;
}
