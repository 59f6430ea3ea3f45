#version 450 core
// Screen-space penumbra gradient (one full-screen triangle): turns the
// three-class soft mask (1 umbra, 0.5 penumbra, 0 lit) into a smooth
// visibility. See runtime/passes/shadows/soft.py for the parameters and
// docs/soft-shadows.md for the derivation and its limits.
//
// Defines from the pass: DIRECTIONS (N, directions per group),
// LINEAR_STEPS (L) and BINARY_STEPS (B) per direction.
//
// Per penumbra fragment (mask R = 0.5):
// 1. S = the screen direction toward the nearest shadow center (the
//    centres' screen positions; u_center_mode 1 moves each centre along its
//    light ray to the fragment's distance from the light first: "where the
//    centre's shadow falls", instead of the centre itself).
// 2. N directions at angles alpha * (2 (k + j) / N - 1), k = 0..N-1, from S
//    (j in [0, 1): a fixed 4x4 interleaved table, so frames are stable);
//    the N opposite directions form the second group.
// 3. Along each direction, up to L evenly spaced samples out to the search
//    radius find the first sample of the wanted class (umbra for the first
//    group, lit for the second), then B bisection steps refine it between
//    that sample and the previous one. R_shadow, R_light = the smallest
//    distances (pixels) found in each group; the search radius where none.
// 4. t = (R_light - R_shadow) / (R_light + R_shadow) in [-1, 1] (1 at the
//    umbra, -1 at the lit side); shadow fraction f(t) by u_profile:
//      0 "sin"      0.5 + 0.5 sin(pi t)          the original form, not monotonic
//      1 "sin_half" 0.5 + 0.5 sin(pi t / 2)      monotonic
//      2 "disc"     0.5 + (t sqrt(1 - t^2) + asin t) / pi: the fraction of a
//                   disc behind a straight edge at t (monotonic)
//      3 "linear"   0.5 + 0.5 t
//    visibility = 1 - f. Umbra: 0; lit and background: 1.
// 5. Where no umbra pixel lies within the search radius along any direction
//    (penumbrae of a thin or many-parted caster overlap and the wedges left
//    no umbra: the original has nothing to search for), u_fallback 1 takes
//    f = the shadowed fraction of u_fallback_taps taps of the hard mask (the
//    light's centre) on a Vogel disk of radius 2 r (d_p - d_c) / d_c / 2
//    (the penumbra half-width for an occluder at the nearest centre's
//    distance d_c), in pixels at the fragment's depth: the convolution of
//    the hard shadow with the light's footprint, exact for a planar occluder
//    parallel to a planar receiver. u_fallback 0 keeps the original
//    (R_shadow = the search radius).
//    The fallback also decides where the pair is not to be trusted: where
//    R_light + R_shadow > u_pair_limit * 2 * (that half-width), an umbra and
//    a lit pixel found farther apart than the penumbra of an occluder at the
//    centre could be (the wedges of a detailed caster cross its own umbra,
//    and the searches meet pieces of umbra that belong to other edges).
//    u_pair_limit <= 0: no limit.
// The search radius: the penumbra width 2 r (d_p - d_n) / d_n of an edge at
// d_n = |centre - light| - (the caster's bounding radius) from the light,
// seen on a receiver at d_p, in pixels at the fragment's depth, times
// u_search_scale, clamped to [u_min_search_px, u_max_search_px].
//
// A directional light (u_light.w = 0: a disc of angular radius theta around
// -direction, u_radius = tan(theta)) has no distance: each formula takes its
// limit for a sphere of radius D tan(theta) at D -> infinity. Distances from
// the light become depths along the light's direction (depth(x) =
// dot(x, direction)); "moved to the fragment's light distance" becomes "moved
// along the light's direction to the fragment's depth"; the segment from the
// point to the light becomes the ray from the point toward -direction, the
// light's cone about it of radius t tan(theta) at t metres; the penumbra
// width of an occluder at depth gap g in front of the receiver is 2 g
// tan(theta) (r (d_p - d_c) / d_c -> tan(theta) (depth(p) - depth(c))).
// The sphere path (w = 1) is computed exactly as before.
//
// u_fallback_taps taps for step 5; u_fallback_disk chooses their disk (soft.py FALLBACK_DISKS).
//
// Outputs: visibility R32F; gradient RGBA16F (debug, AOV-free):
// R_light px, R_shadow px, search radius px, texture reads of this fragment.
uniform sampler2D u_mask;       // RG16F soft mask
uniform sampler2D u_position;   // G-buffer RGBA32F: world xyz, a = covered
uniform mat4 u_view_proj;       // world -> clip
uniform vec2 u_size;            // W, H pixels
uniform float u_px_per_metre;   // pixels per metre at view depth 1 m (proj[1][1] * H / 2)
uniform vec4 u_light;           // homogeneous light (common/light.glsl): (centre, 1) or (-direction, 0)
uniform float u_radius;         // w = 1: light radius, metres; w = 0: tan(theta) of the disc
uniform float u_alpha;          // radians
uniform int u_profile;
uniform int u_center_mode;      // 0: the centre; 1: the centre moved to the fragment's light distance; 2: as 1, of the caster between the point and the light
uniform float u_search_scale;
uniform float u_min_search_px;
uniform float u_max_search_px;
#include "shadows/common/range.glsl"
uniform int u_center_count;
uniform sampler2D u_hard;       // RG16F hard mask of the light's centre (R = 1 shadowed)
uniform int u_fallback;         // 0: none (the original), 1: hard-mask disk where no umbra is found
uniform sampler2D u_normal;     // G-buffer normal (xyz world, facing the camera)
uniform int u_fallback_taps;    // taps of the fallback's disk
uniform int u_fallback_disk;    // 0 screen disk, nearest texel; 1 the light's disc on the receiver's tangent plane, bilinear; 2 screen disk, bilinear
uniform int u_fallback_rotate;  // 1: the disk turns per pixel by the 4x4 table
uniform float u_pair_limit;     // > 0: the fallback also where R_light + R_shadow > u_pair_limit * 2 * half_width

// Shadow centres: xyz world metres, w = the caster's bounding radius (metres).
layout(std430, binding = 0) readonly buffer Centers { vec4 centers[]; };

layout(location = 0) out float out_visibility;
layout(location = 1) out vec4 out_gradient;

const float PI = 3.14159265358979;
const float BAYER[16] = float[16](0.0, 8.0, 2.0, 10.0, 12.0, 4.0, 14.0, 6.0,
                                  3.0, 11.0, 1.0, 9.0, 15.0, 7.0, 13.0, 5.0);

int reads = 0;

// Whether the mask at window position x (pixels) holds the wanted class:
// want 1 umbra (R > 0.75), want 0 lit (R < 0.25; background is lit).
// Off-screen samples match nothing.
bool matches(vec2 x, int want)
{
    ivec2 q = ivec2(floor(x));
    if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, ivec2(u_size))))
        return false;
    ++reads;
    float r = texelFetch(u_mask, q, 0).r;
    return want == 1 ? r > 0.75 : r < 0.25;
}

// Distance (pixels) from `origin` along unit `dir` to the first sample of
// class `want`, or -1 when none lies within `radius`.
float search(vec2 origin, vec2 dir, float radius, int want)
{
    float lo = 0.0;
    float hi = -1.0;
    for (int i = 1; i <= LINEAR_STEPS; ++i) {
        float x = radius * float(i) / float(LINEAR_STEPS);
        if (matches(origin + dir * x, want)) {
            hi = x;
            break;
        }
        lo = x;
    }
    if (hi < 0.0)
        return -1.0;
    for (int j = 0; j < BINARY_STEPS; ++j) {
        float mid = 0.5 * (lo + hi);
        if (matches(origin + dir * mid, want))
            hi = mid;
        else
            lo = mid;
    }
    return 0.5 * (lo + hi);
}

float profile(float t)
{
    t = clamp(t, -1.0, 1.0);
    if (u_profile == 0)
        return 0.5 + 0.5 * sin(PI * t);
    if (u_profile == 1)
        return 0.5 + 0.5 * sin(0.5 * PI * t);
    if (u_profile == 2)
        return clamp(0.5 + (t * sqrt(max(1.0 - t * t, 0.0)) + asin(t)) / PI, 0.0, 1.0);
    return 0.5 + 0.5 * t;
}

// A caster whose bounding sphere holds the light (the walls of a room around a lamp) has no shadow centre
// worth the name: it would win every pick and say nothing of where an occluder is. A directional light
// lies outside every sphere.
bool encloses_light(vec4 center, bool directional, vec3 light_c)
{
    return !directional && distance(center.xyz, light_c) < center.w;
}

void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 p = texelFetch(u_position, pixel, 0);
    reads = 1;
    if (p.a == 0.0) {
        out_visibility = 1.0;
        out_gradient = vec4(0.0, 0.0, 0.0, float(reads));
        return;
    }
    if (beyond_range(p.xyz)) {  // the light adds nothing here: lit, no reads recorded
        out_visibility = 1.0;
        out_gradient = vec4(0.0);
        return;
    }
    float cls = texelFetch(u_mask, pixel, 0).r;
    ++reads;
    if (cls > 0.75 || cls < 0.25) {
        out_visibility = cls > 0.75 ? 0.0 : 1.0;
        out_gradient = vec4(0.0, 0.0, 0.0, float(reads));
        return;
    }

    // 1. The nearest shadow centre on the screen.
    vec2 frag = gl_FragCoord.xy;
    bool directional = u_light.w == 0.0;
    vec3 light_c = u_light.xyz;     // w = 1: the light's centre
    vec3 travel = -u_light.xyz;     // w = 0: the unit direction the light travels
    float d_p = directional ? 0.0 : distance(p.xyz, light_c);
    float best = 1e30;
    int nearest = -1;
    vec2 target = frag;
    for (int i = 0; i < u_center_count; ++i) {
        if (encloses_light(centers[i], directional, light_c))
            continue;
        vec3 c = centers[i].xyz;
        if (u_center_mode >= 1) {
            if (directional) {
                c = c + travel * dot(p.xyz - c, travel);
            } else {
                vec3 rel = c - light_c;
                c = light_c + rel * (d_p / max(length(rel), 1e-6));
            }
        }
        vec4 clip = u_view_proj * vec4(c, 1.0);
        if (clip.w <= 1e-6)
            continue;
        vec2 s = (clip.xy / clip.w * 0.5 + 0.5) * u_size;
        float dist2 = dot(s - frag, s - frag);
        if (dist2 < best) {
            best = dist2;
            nearest = i;
            target = s;
        }
    }
    if (u_center_mode == 2) {
        // The caster between the point and the light: the bounding sphere nearest (relative to its radius
        // plus the light cone's radius there) to the segment from the point to the light's centre.
        // Directional: the ray from the point toward the light, the cone's radius t tan(theta) at t metres.
        vec3 seg = directional ? u_light.xyz : light_c - p.xyz;
        float seg2 = max(dot(seg, seg), 1e-12);
        float pick_score = 1.0;
        int pick = -1;
        for (int i = 0; i < u_center_count; ++i) {
            vec4 c = centers[i];
            if (encloses_light(c, directional, light_c))
                continue;
            float score;
            if (directional) {
                float t = max(dot(c.xyz - p.xyz, seg), 0.0);
                score = distance(c.xyz, p.xyz + t * seg) / max(c.w + u_radius * t, 1e-6);
            } else {
                float s = clamp(dot(c.xyz - p.xyz, seg) / seg2, 0.0, 1.0);
                score = distance(c.xyz, p.xyz + s * seg) / max(c.w + u_radius * s, 1e-6);
            }
            if (score < pick_score) {
                pick_score = score;
                pick = i;
            }
        }
        if (pick >= 0) {
            vec3 c = centers[pick].xyz;
            if (directional) {
                c = c + travel * dot(p.xyz - c, travel);
            } else {
                vec3 rel = c - light_c;
                c = light_c + rel * (d_p / max(length(rel), 1e-6));
            }
            vec4 clip = u_view_proj * vec4(c, 1.0);
            if (clip.w > 1e-6) {
                nearest = pick;
                target = (clip.xy / clip.w * 0.5 + 0.5) * u_size;
                best = dot(target - frag, target - frag);
            }
        }
    }
    vec2 toward = vec2(1.0, 0.0);
    float alpha = PI;
    if (nearest >= 0 && best > 0.25) {
        toward = (target - frag) / sqrt(best);
        alpha = u_alpha;
    }

    // The search radius from the nearest caster's penumbra width; the
    // fallback's disk from the penumbra width of an occluder at its centre.
    float radius = u_max_search_px;
    float half_width = 0.5 * u_max_search_px;
    float d_c_fb = max(d_p, 1e-3);
    float gap_fb = 0.0;  // directional: depth of the receiver behind the nearest centre, metres
    if (nearest >= 0) {
        vec4 c = centers[nearest];
        float scale = u_px_per_metre / max((u_view_proj * vec4(p.xyz, 1.0)).w, 1e-6);
        if (directional) {
            // The sphere's r / d -> tan(theta), d_p - d_c -> the depth gap along the light.
            float gap = dot(p.xyz - c.xyz, travel);
            float width = 2.0 * u_radius * max(gap + c.w, 0.0);
            radius = clamp(u_search_scale * width * scale, u_min_search_px, u_max_search_px);
            half_width = clamp(u_radius * max(gap, 0.0) * scale, 1.0, u_max_search_px);
            gap_fb = max(gap, 0.0);
        } else {
            float d_c = max(distance(c.xyz, light_c), max(2.0 * u_radius, 1e-3));
            float d_n = max(d_c - c.w, max(2.0 * u_radius, 1e-3));
            float width = 2.0 * u_radius * max(d_p - d_n, 0.0) / d_n;
            radius = clamp(u_search_scale * width * scale, u_min_search_px, u_max_search_px);
            half_width = clamp(u_radius * max(d_p - d_c, 0.0) / d_c * scale, 1.0, u_max_search_px);
            d_c_fb = d_c;
        }
    }

    // 2-3. Two groups of N directions, a search along each.
    float jitter = (BAYER[(pixel.y & 3) * 4 + (pixel.x & 3)] + 0.5) / 16.0;
    float r_shadow = 1e30;
    float r_light = 1e30;
    for (int k = 0; k < DIRECTIONS; ++k) {
        float angle = alpha * (2.0 * (float(k) + jitter) / float(DIRECTIONS) - 1.0);
        float ca = cos(angle), sa = sin(angle);
        vec2 dir = vec2(ca * toward.x - sa * toward.y, sa * toward.x + ca * toward.y);
        float s = search(frag, dir, radius, 1);
        if (s >= 0.0)
            r_shadow = min(r_shadow, s);
        float l = search(frag, -dir, radius, 0);
        if (l >= 0.0)
            r_light = min(r_light, l);
    }
    bool umbra_found = r_shadow < 1e29;
    r_shadow = min(r_shadow, radius);
    r_light = min(r_light, radius);
    bool trusted = u_pair_limit <= 0.0 || r_light + r_shadow <= u_pair_limit * 2.0 * half_width;

    // 4. The profile.
    float sum = r_light + r_shadow;
    float t = sum > 0.0 ? (r_light - r_shadow) / sum : 0.0;
    float f = profile(t);

    // 5. No umbra within reach: the hard shadow over the light's footprint.
    if (((!umbra_found || !trusted) && u_fallback == 1) || u_fallback == 2) {
        const float GOLDEN_ANGLE = 2.39996322972865332;
        float turn = u_fallback_rotate == 1 ? 2.0 * PI * jitter : 0.0;
        float shadowed = 0.0;
        if (u_fallback_disk == 0) {
            for (int i = 0; i < u_fallback_taps; ++i) {
                float rad = half_width * sqrt((float(i) + 0.5) / float(u_fallback_taps));
                float ang = float(i) * GOLDEN_ANGLE + turn;
                ivec2 q = clamp(ivec2(floor(frag + rad * vec2(cos(ang), sin(ang)))), ivec2(0), ivec2(u_size) - 1);
                ++reads;
                if (texelFetch(u_hard, q, 0).r > 0.5)
                    shadowed += 1.0;
            }
        }
        if (u_fallback_disk == 2) {
            for (int i = 0; i < u_fallback_taps; ++i) {
                float rad = half_width * sqrt((float(i) + 0.5) / float(u_fallback_taps));
                float ang = float(i) * GOLDEN_ANGLE + turn;
                ++reads;
                shadowed += texture(u_hard, clamp((frag + rad * vec2(cos(ang), sin(ang))) / u_size,
                                                  0.5 / u_size, 1.0 - 0.5 / u_size)).r;
            }
        }
        if (u_fallback_disk == 1) {
            // The light's disc seen through an occluder at d_c, on the receiver's tangent plane: offsets of
            // radius r (d_p - d_c) / d_c perpendicular to the light ray, each moved along its ray from the
            // light's centre onto the tangent plane, projected and read bilinearly. Directional: radius
            // tan(theta) x the depth gap, each offset moved along the light's direction onto the plane.
            ++reads;
            vec3 n = texelFetch(u_normal, pixel, 0).xyz;
            vec3 ray = directional ? travel : p.xyz - light_c;
            vec3 w = ray / max(length(ray), 1e-6);
            vec3 a = normalize(abs(w.y) < 0.9 ? cross(w, vec3(0.0, 1.0, 0.0)) : cross(w, vec3(1.0, 0.0, 0.0)));
            vec3 b = cross(w, a);
            float world = directional ? u_radius * gap_fb : u_radius * max(d_p - d_c_fb, 0.0) / d_c_fb;
            float plane = dot(n, ray);
            for (int i = 0; i < u_fallback_taps; ++i) {
                float rad = world * sqrt((float(i) + 0.5) / float(u_fallback_taps));
                float ang = float(i) * GOLDEN_ANGLE + turn;
                vec3 q = p.xyz + rad * (cos(ang) * a + sin(ang) * b);
                if (directional) {
                    if (abs(plane) > 1e-4)
                        q += travel * (dot(n, p.xyz - q) / plane);
                } else {
                    float den = dot(n, q - light_c);
                    if (abs(den) > 1e-4 * abs(plane) && plane / den > 0.0)
                        q = light_c + (q - light_c) * (plane / den);
                }
                vec4 clip = u_view_proj * vec4(q, 1.0);
                vec2 s = (clip.xy / max(clip.w, 1e-6) * 0.5 + 0.5);
                ++reads;
                shadowed += texture(u_hard, clamp(s, 0.5 / u_size, 1.0 - 0.5 / u_size)).r;
            }
        }
        f = shadowed / float(u_fallback_taps);
        r_shadow = -half_width;  // recorded as negative: the fallback decided
    }
    out_visibility = 1.0 - f;
    out_gradient = vec4(r_light, r_shadow, radius, float(reads));
}
