#version 450 core
// Screen-space reflection trace: one ray per covered pixel with roughness < u_cutoff.
//
// Ray: from the G-buffer position p along R = reflect(-V, N), V toward the eye, N the G-buffer
// normal; u_max_distance metres long, clipped at the near plane. It is marched in screen space
// (GL window pixels, y up) with perspective-correct depth: with k = 1/w linear along the
// projected segment, the ray's linear view depth at parameter t in [0, 1] is 1 / mix(k0, k1, t).
// The scene depth is the Hi-Z pyramid (linear view depth, min of each 2x2, level 0 exact).
//
// TRACE_HIZ 1: hierarchical traversal (cell by cell, one level up after a cell the ray passes
//   in front of, one level down where it may be behind the cell's nearest surface, advancing to
//   where it crosses that depth); a level-0 pixel the ray reaches is the hit candidate.
// TRACE_HIZ 0: linear DDA-style march (McGuire & Mara 2014): fixed stride in pixels, at least
//   1 + 3 roughness / cutoff and at least the clipped screen length / u_steps, then a binary
//   search between the last sample in front and the first not in front.
//
// Validation of a candidate at pixel c with ray depth d and scene depth z (classify()):
// background (BACKGROUND_DEPTH), d - z > u_thickness (linear view depth: the ray passes behind)
// and hits within u_self_px of the start are passed, and the march goes on. Otherwise the ray
// stops there: it is a hit only if the hit surface faces against the ray (dot(N_hit, R) < 0)
// and the ray crosses the tangent plane of pixel c (its G-buffer position and normal) within
// u_plane_px of that pixel; else it entered the depth slab through a discontinuity (it runs
// into geometry the depth buffer does not show, e.g. an object's hidden underside) and is a
// miss. Rays leaving the screen (t beyond the frame) or u_max_distance miss.
// Confidence = edge fade (linear over u_edge_fade of the frame width/height from each border)
// x distance fade (last 10 % of u_max_distance).
//
// Outputs: 0 ssr = (lit bilinear at the hit's screen point, confidence); 1 ssr_hit = (world
// point where the ray crosses the hit pixel's tangent plane, confidence); 2 ray = world distance
// from p to that point (0 on a miss).
#include "ssr/common.glsl"

uniform sampler2D u_position;   // RGBA32F world xyz, a covered
uniform sampler2D u_normal;     // RGBA16F world unit normal facing the camera
uniform sampler2D u_material;   // RGBA8 g = perceptual roughness
uniform sampler2D u_lit;        // RGBA32F lit radiance (ssr_source)
uniform sampler2D u_hiz;        // R32F min linear view depth pyramid
uniform int u_hiz_levels;
uniform mat4 u_view;            // world -> view
uniform mat4 u_proj;            // view -> clip
uniform vec3 u_eye;
uniform vec2 u_size;            // frame (W, H)
uniform float u_near;
uniform float u_cutoff;
uniform float u_max_distance;
uniform float u_thickness;
uniform int u_steps;
uniform float u_edge_fade;      // fraction of W (left/right) and H (top/bottom)
uniform float u_self_px;        // hits closer than this to the start (pixels) are self-hits
uniform float u_min_view_cos;   // hit pixels whose normal is more grazing to the eye are silhouettes
uniform float u_plane_px;       // the ray must cross the hit pixel's tangent plane within this many pixels of it

layout(location = 0) out vec4 out_ssr;
layout(location = 1) out vec4 out_hit;
layout(location = 2) out float out_ray;

vec2 g_s0, g_ds;
float g_k0, g_dk;

float ray_depth(float t) { return 1.0 / (g_k0 + t * g_dk); }
vec2 ray_screen(float t) { return g_s0 + t * g_ds; }
ivec2 ray_pixel(float t) { return clamp(ivec2(floor(ray_screen(t))), ivec2(0), ivec2(u_size) - 1); }
float scene_depth(ivec2 c) { return texelFetch(u_hiz, c, 0).r; }

// The world point p + r s where the ray crosses the tangent plane of pixel c (G-buffer position
// and normal there), and its screen position.
vec2 g_plane_screen;
vec3 g_plane_point;

// Pixel c (world point p_c, normal n_c) lies on a silhouette when a 4-neighbour is background or
// lies off c's tangent plane by more than two pixel footprints (depth / focal length in pixels).
bool silhouette(ivec2 c, vec3 p_c, vec3 n_c)
{
    float footprint = 2.0 * scene_depth(c) / (u_proj[1][1] * 0.5 * u_size.y);
    const ivec2 nb[4] = ivec2[4](ivec2(1, 0), ivec2(-1, 0), ivec2(0, 1), ivec2(0, -1));
    for (int k = 0; k < 4; ++k) {
        ivec2 q = clamp(c + nb[k], ivec2(0), ivec2(u_size) - 1);
        vec4 p_q = texelFetch(u_position, q, 0);
        if (p_q.a < 0.5 || abs(dot(p_q.xyz - p_c, n_c)) > footprint)
            return true;
    }
    return false;
}

// A candidate at ray parameter t in pixel c: ACCEPT (a valid hit), PASS (the ray passes behind
// the surface beyond the thickness, or a self-hit: march on) or BLOCK (the ray is behind the
// surface within the thickness but did not cross it there: it ran into geometry screen space
// cannot see, e.g. the hidden underside of an object; the ray stops as a miss).
const int ACCEPT = 0, PASS = 1, BLOCK = 2;
int classify(float t, ivec2 c, vec3 p, vec3 r)
{
    float z = scene_depth(c);
    if (z >= 0.5 * BACKGROUND_DEPTH)
        return PASS;
    float d = ray_depth(t);
    if (d - z > u_thickness)
        return PASS;                // the ray passes behind the surface
    if (length(ray_screen(t) - g_s0) < u_self_px)
        return PASS;                // self-hit near the start
    vec3 n_hit = texelFetch(u_normal, c, 0).xyz;
    float facing = dot(n_hit, r);
    if (facing >= 0.0)
        return BLOCK;               // the back side of the surface: no visible hit
    vec3 p_hit = texelFetch(u_position, c, 0).xyz;
    if (dot(n_hit, normalize(u_eye - p_hit)) < u_min_view_cos && silhouette(c, p_hit, n_hit))
        return BLOCK;               // a silhouette pixel: the ray may as well hit its hidden side
    g_plane_point = p + r * (dot(p_hit - p, n_hit) / facing);
    vec4 h = u_proj * (u_view * vec4(g_plane_point, 1.0));
    if (h.w <= 0.0)
        return BLOCK;
    g_plane_screen = (h.xy / h.w * 0.5 + 0.5) * u_size;
    vec2 off = abs(g_plane_screen - (vec2(c) + 0.5));
    if (max(off.x, off.y) > 0.5 + u_plane_px)
        return BLOCK;               // entered through a depth discontinuity, not a crossing
    return ACCEPT;
}

void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    out_ssr = vec4(0.0);
    out_hit = vec4(0.0);
    out_ray = 0.0;
    vec4 position = texelFetch(u_position, pixel, 0);
    if (position.a < 0.5)
        return;
    float roughness = texelFetch(u_material, pixel, 0).g;
    if (roughness >= u_cutoff)
        return;
    vec3 n = normalize(texelFetch(u_normal, pixel, 0).xyz);
    vec3 v = normalize(u_eye - position.xyz);
    vec3 r = reflect(-v, n);

    vec3 p0 = (u_view * vec4(position.xyz, 1.0)).xyz;
    vec3 dir = normalize(mat3(u_view) * r);
    float len = u_max_distance;
    if (p0.z + dir.z * len > -u_near)
        len = (-u_near - p0.z) / dir.z * 0.999;    // toward the camera: stop at the near plane
    if (len <= 0.0)
        return;
    vec3 p1 = p0 + dir * len;
    vec4 h0 = u_proj * vec4(p0, 1.0);
    vec4 h1 = u_proj * vec4(p1, 1.0);
    g_k0 = 1.0 / h0.w;
    g_dk = 1.0 / h1.w - g_k0;
    g_s0 = (h0.xy * g_k0 * 0.5 + 0.5) * u_size;
    vec2 s1 = (h1.xy / h1.w * 0.5 + 0.5) * u_size;
    g_ds = s1 - g_s0;
    float px_len = length(g_ds);
    if (px_len < 1.0)
        return;                     // along the view axis: screen space cannot resolve it
    // Clip to the frame: beyond t_end the ray has left the screen (a miss).
    float t_end = 1.0;
    for (int a = 0; a < 2; ++a) {
        if (g_ds[a] > 0.0)
            t_end = min(t_end, (u_size[a] - g_s0[a]) / g_ds[a]);
        else if (g_ds[a] < 0.0)
            t_end = min(t_end, -g_s0[a] / g_ds[a]);
    }
    t_end = max(t_end - 1e-4 / px_len, 0.0);
    float t_start = 1.0 / px_len;   // one pixel away from the start
    bool found = false;
    float t_hit = 0.0;
    ivec2 c_hit = ivec2(0);

#if TRACE_HIZ
    int max_level = u_hiz_levels - 1;
    int level = 0;
    float t = t_start;
    float eps_t = 0.005 / max(abs(g_ds.x), abs(g_ds.y));
    for (int i = 0; i < u_steps && t < t_end; ++i) {
        vec2 s = ray_screen(t);
        ivec2 cell = ivec2(floor(s)) >> level;
        float zmin = texelFetch(u_hiz, cell, level).r;
        float size = float(1 << level);
        float t_exit = t_end;
        for (int a = 0; a < 2; ++a) {
            if (g_ds[a] > 0.0)
                t_exit = min(t_exit, ((float(cell[a]) + 1.0) * size - g_s0[a]) / g_ds[a]);
            else if (g_ds[a] < 0.0)
                t_exit = min(t_exit, (float(cell[a]) * size - g_s0[a]) / g_ds[a]);
        }
        t_exit = max(t_exit, t);
        float d_here = ray_depth(t);
        float d_exit = ray_depth(t_exit);
        if (max(d_here, d_exit) < zmin) {          // in front of everything in the cell
            t = t_exit + eps_t;
            level = min(level + 1, max_level);
            continue;
        }
        float t_cross = t;
        if (d_here < zmin && g_dk != 0.0)           // advance to the crossing of the nearest depth
            t_cross = clamp((1.0 / zmin - g_k0) / g_dk, t, t_exit);
        if (level > 0) {
            t = t_cross;
            level -= 1;
            continue;
        }
        int verdict = classify(t_cross, cell, position.xyz, r);
        if (verdict != PASS) {
            found = verdict == ACCEPT;
            t_hit = t_cross;
            c_hit = cell;
            break;
        }
        t = t_exit + eps_t;                         // hidden or rejected: walk on at level 0
    }
#else
    float stride = max(1.0 + 3.0 * roughness / u_cutoff, (t_end - t_start) * px_len / float(u_steps));
    float dt = stride / px_len;
    float t_prev = t_start;
    bool prev_front = true;
    for (int i = 0; i < u_steps && t_prev < t_end; ++i) {
        float t = min(t_prev + dt, t_end);
        ivec2 c = ray_pixel(t);
        bool front = ray_depth(t) < scene_depth(c);
        if (!front) {
            float th = t;
            if (prev_front) {                       // binary search for the first t not in front
                float lo = t_prev, hi = t;
                for (int j = 0; j < 8; ++j) {
                    float mid = 0.5 * (lo + hi);
                    if (ray_depth(mid) < scene_depth(ray_pixel(mid)))
                        lo = mid;
                    else
                        hi = mid;
                }
                th = hi;
            }
            ivec2 ch = ray_pixel(th);
            int verdict = classify(th, ch, position.xyz, r);
            if (verdict != PASS) {
                found = verdict == ACCEPT;
                t_hit = th;
                c_hit = ch;
                break;
            }
        }
        prev_front = front;
        t_prev = t;
    }
#endif

    if (!found)
        return;
    vec3 hit_position = g_plane_point;
    vec2 s = g_plane_screen;
    vec2 edge = min(s, u_size - s) / (u_edge_fade * u_size);
    float confidence = clamp(min(edge.x, edge.y), 0.0, 1.0);
    float distance = length(hit_position - position.xyz);
    confidence *= 1.0 - smoothstep(0.9, 1.0, distance / u_max_distance);
    if (confidence <= 0.0)
        return;
    out_ssr = vec4(textureLod(u_lit, s / u_size, 0.0).rgb, confidence);  // bilinear (u_lit's sampler)
    out_hit = vec4(hit_position, confidence);
    out_ray = distance;
}
