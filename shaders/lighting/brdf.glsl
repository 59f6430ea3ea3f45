// Cook-Torrance microfacet BRDF (metallic/roughness), shared by the lighting shaders.
// docs/runtime.md gives the formulas; tests/test_pbr.py evaluates the same ones in numpy.
//
//   alpha = max(roughness, MIN_PERCEPTUAL_ROUGHNESS)^2            (perceptual roughness squared)
//   D     = alpha^2 / (pi ((n.h)^2 (alpha^2 - 1) + 1)^2)              GGX / Trowbridge-Reitz
//   V     = 0.5 / (n.l sqrt((n.v)^2 (1 - alpha^2) + alpha^2)
//                + n.v sqrt((n.l)^2 (1 - alpha^2) + alpha^2))      height-correlated Smith
//                                                                     (Heitz 2014), = G / (4 n.l n.v)
//   F     = F0 + (1 - F0) (1 - v.h)^5,  F0 = mix(0.04, base colour, metallic)   Schlick
//   f     = (1 - metallic) (1 - F) base colour / pi  +  D V F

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

// BRDF times n.l for one light direction l (unit), view direction v (unit, towards the eye).
vec3 cook_torrance_cos(vec3 n, vec3 v, vec3 l, vec3 base_color, float metallic, float roughness)
{
    float n_dot_l = dot(n, l);
    if (n_dot_l <= 0.0)
        return vec3(0.0);
    float n_dot_v = max(dot(n, v), MIN_N_DOT_V);
    vec3 h = normalize(v + l);
    float n_dot_h = clamp(dot(n, h), 0.0, 1.0);
    float v_dot_h = clamp(dot(v, h), 0.0, 1.0);
    float alpha = ggx_alpha(roughness);
    vec3 f = f_schlick(specular_f0(base_color, metallic), v_dot_h);
    vec3 specular = d_ggx(n, h, n_dot_h, alpha) * v_smith_ggx_correlated(n_dot_v, n_dot_l, alpha) * f;
    vec3 diffuse = (1.0 - metallic) * (vec3(1.0) - f) * base_color * (1.0 / PI);
    return (diffuse + specular) * n_dot_l;
}
