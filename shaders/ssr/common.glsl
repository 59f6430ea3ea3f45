// Shared by the SSR shaders (runtime/passes/ssr/, docs/ssr.md).
const float BACKGROUND_DEPTH = 1e30;  // Hi-Z value of background pixels and padding (never hit)

// The same-surface test of every SSR pass: the point p_q (unit normal n_q) shows the surface of p (unit normal
// n) when it lies within two pixel footprints (metres at p's depth) of p's tangent plane and the normals are
// within acos(same_normal_cos) (runtime/passes/ssr/hiz.SAME_NORMAL_COS).
bool same_surface(vec3 p, vec3 n, float footprint, vec3 p_q, vec3 n_q, float same_normal_cos)
{
    return abs(dot(p_q - p, n)) <= 2.0 * footprint && dot(n_q, n) >= same_normal_cos;
}

// Octahedral encoding of a unit vector into [-1, 1]^2 (the half-resolution rays' keys: packSnorm2x16
// of it, 16 bits a component: the decoded normal is within ~0.01 degrees).
vec2 oct_encode(vec3 n)
{
    vec2 e = n.xy / (abs(n.x) + abs(n.y) + abs(n.z));
    return n.z >= 0.0 ? e : (1.0 - abs(e.yx)) * vec2(e.x >= 0.0 ? 1.0 : -1.0, e.y >= 0.0 ? 1.0 : -1.0);
}

vec3 oct_decode(vec2 e)
{
    vec3 n = vec3(e, 1.0 - abs(e.x) - abs(e.y));
    if (n.z < 0.0)
        n.xy = (1.0 - abs(n.yx)) * vec2(n.x >= 0.0 ? 1.0 : -1.0, n.y >= 0.0 ? 1.0 : -1.0);
    return normalize(n);
}

