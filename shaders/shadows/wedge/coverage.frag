#version 450 core
// Wedge method, step `wedges`, fragment stage (after Assarsson & Akenine-
// Moller 2003): for the G-buffer point P of this pixel, the signed fraction
// of the sphere light that the wedge's silhouette edge hides, relative to
// the light's centre.
//
// 1. The light seen from P: n = (c - P) / D, the plane through the centre c
//    perpendicular to n, and on it the disc where the cone P sees the
//    sphere in meets it (radius r D / sqrt(D^2 - r^2)); 2D coordinates in
//    units of that radius, basis (t1, t2) with t1 x t2 = n.
// 2. The edge, clipped to the slab between P and that plane (eps D < z < D,
//    z = (X - P) . n), projected from P onto the plane: a segment a -> b,
//    then clipped to the unit disc: p -> q (none: nothing hidden).
// 3. The winding number of the occluders at a point x of the light changes
//    by -sign(p x q) where the segment centre -> x crosses p -> q (the
//    occluder lies to its left). So the occluded area changes, relative to
//    the centre's, by -sign(p x q) times the area of the disc behind p -> q
//    as seen from the centre: G = (phi - p x q) / 2 signed (phi the signed
//    angle from p to q, p x q twice the triangle (0, p, q)), as a fraction
//    of the light -G / pi. Exact for a uniform disc; summed over the edges
//    it gives the occluded fraction of the light: the paper's
//    "edge + centre" coverage, analytically (no 4D texture).
// 4. With TARGETS > 0, the same crossings for SAMPLES fixed points of the
//    disc (Vogel spiral): each sample's count changes by -sign(p x q) where
//    centre -> sample crosses p -> q, packed 3 signed base-256 digits per
//    float channel (exact: integers < 2^24), 12 per RGBA32F target.
// Everything adds (blending ONE, ONE): location 0 R = sum of -G / pi.
//
// A directional light (u_light.w = 0, the disc of angular radius theta
// around the unit u_light.xyz) is seen from P in the cone of a sphere of
// radius sin(theta) (u_radius) at P + u_light.xyz: n = u_light.xyz, D = 1,
// the disc's radius on the plane tan(theta), all by the same formulas. What
// differs: the light lies at infinity, so the edge is not clipped at z = D
// (every part in front of P, z > eps max(z of the ends), counts) -- the
// sphere's clip would drop the parts more than 1 m away. The coordinates a,
// b are then the edge's angles from the axis in units of tan(theta): the
// coverage depends on P only through the edge's position relative to P,
// exactly (no distant proxy sphere).
uniform sampler2D u_position;   // G-buffer RGBA32F: world xyz, a = covered
uniform vec4 u_light;           // homogeneous light (common/light.glsl); xyz = the light centre, world metres,
                                // or the unit direction toward a directional light (w = 0)
uniform float u_radius;         // light radius, metres; directional: sin(angular radius)

in WEDGE { flat vec3 e0; flat vec3 e1; } w;

layout(location = 0) out vec2 out_coverage;
#if TARGETS > 0
layout(location = 1) out vec4 out_counts[TARGETS];
const vec2 SAMPLE[SAMPLES] = vec2[SAMPLES](SAMPLE_POINTS);
const float DIGIT[3] = float[3](1.0, 256.0, 65536.0);
#endif

const float PI = 3.14159265358979;
const float EPS = 1e-3;
const float ENDLESS = 3.0e38;  // the far clip of a light at infinity

#include "common/light.glsl"
#include "shadows/common/range.glsl"

// A fragment whose edge hides nothing adds nothing: dropped (no blending).
void nothing()
{
    discard;
}

void main()
{
    vec4 pw = texelFetch(u_position, ivec2(gl_FragCoord.xy), 0);
    vec3 P = pw.xyz;
    vec3 toc = toward_light(u_light, P);  // directional: the unit direction, D = 1
    float D = length(toc);
    if (pw.a == 0.0 || D <= u_radius * 1.0001 || beyond_range(P)) {
        nothing();
        return;
    }
    vec3 n = toc / D;
    // 2. clip the edge to eps D <= z <= D (directional: eps max(za, zb) <= z)
    vec3 A = w.e0, B = w.e1;
    float za = dot(A - P, n), zb = dot(B - P, n);
    bool endless = u_light.w == 0.0;
    float far = endless ? ENDLESS : D;
    float lo = EPS * (endless ? max(za, zb) : D);
    if (lo <= 0.0) {  // directional: the whole edge behind P
        nothing();
        return;
    }
    float s0 = 0.0, s1 = 1.0;
    float dz = zb - za;
    if (abs(dz) < 1e-12) {
        if (za < lo || za > far) { nothing(); return; }
    } else {
        float t_lo = (lo - za) / dz, t_hi = (far - za) / dz;
        s0 = max(s0, min(t_lo, t_hi));
        s1 = min(s1, max(t_lo, t_hi));
    }
    if (s0 >= s1) {
        nothing();
        return;
    }
    vec3 X0 = mix(A, B, s0) - P, X1 = mix(A, B, s1) - P;
    vec3 helper = abs(n.x) < 0.9 ? vec3(1.0, 0.0, 0.0) : vec3(0.0, 1.0, 0.0);
    vec3 t1 = normalize(cross(helper, n));
    vec3 t2 = cross(n, t1);  // t1 x t2 = n
    float rp = u_radius * D / sqrt(D * D - u_radius * u_radius);
    vec2 a = vec2(dot(X0, t1), dot(X0, t2)) * (D / (max(dot(X0, n), lo) * rp));
    vec2 b = vec2(dot(X1, t1), dot(X1, t2)) * (D / (max(dot(X1, n), lo) * rp));
    // clip a -> b to the unit disc
    vec2 ab = b - a;
    float qa = dot(ab, ab);
    float qb = dot(a, ab);
    float qc = dot(a, a) - 1.0;
    float disc = qb * qb - qa * qc;
    if (qa < 1e-20 || disc <= 0.0) {
        nothing();
        return;
    }
    float root = sqrt(disc);
    float u0 = max((-qb - root) / qa, 0.0);
    float u1 = min((-qb + root) / qa, 1.0);
    if (u0 >= u1) {
        nothing();
        return;
    }
    vec2 p = a + u0 * ab, q = a + u1 * ab;
    float cr = p.x * q.y - p.y * q.x;
    float phi = atan(cr, dot(p, q));
    float g = 0.5 * (phi - cr);
    out_coverage = vec2(-g / PI, 0.0);
#if TARGETS > 0
    vec4 acc[TARGETS];
    for (int t = 0; t < TARGETS; ++t)
        acc[t] = vec4(0.0);
    float delta = cr > 0.0 ? -1.0 : 1.0;
    vec2 qp = q - p;
    for (int k = 0; k < SAMPLES; ++k) {
        vec2 s = SAMPLE[k];
        bool beyond = (qp.x * (s.y - p.y) - qp.y * (s.x - p.x)) * cr < 0.0;
        bool within = (p.x * s.y - p.y * s.x) * cr >= 0.0 && (s.x * q.y - s.y * q.x) * cr >= 0.0;
        if (beyond && within)
            acc[k / 12][(k % 12) / 3] += delta * DIGIT[k % 3];
    }
    for (int t = 0; t < TARGETS; ++t)
        out_counts[t] = acc[t];
#endif
}
