#version 450 core
// Hi-Z level 0 and the pixel classes, one fragment per frame pixel (docs/ssr.md, "Hi-Z" and
// "Pixel classes").
//
// Level 0 (out_hiz, RG32F): per pixel, the nearest linear view depth (metres along the
// view axis, positive in front) of the pixel's tangent plane over the pixel's square. The G-buffer
// gives the plane: the float32 world position at the pixel centre and the normal; 1/depth is affine
// in screen space on a plane, so the nearest point of the square is a corner:
//   1/z(corner) = 1/z_c + (+-gx +- gy) / 2,  g = d(1/z)/d(pixel) = dD/dpixel . n / (P . n)
// (view space: P the centre point, n the normal, D(s) the eye ray through s with D.z = -1).
// The value is clamped to [u_min_fraction z_c, z_c] (planes seen edge-on would reach the eye).
// Channel g: the farthest depth the pixel's surface may occupy: the farthest depth of the plane over
// the square (the opposite corner, clamped to [z_c, z_c / u_min_fraction]) and, behind it, the
// object's back where the second depth layer has one (u_back > z_c), else u_thickness more; 0 on the
// background. A ray behind it over a cell passes behind every surface there.
// A ray in front of this depth over a pixel is in front of the pixel's surface there, so the
// traversal may skip a cell only where no tangent plane of it can be crossed.
// Background pixels hold BACKGROUND_DEPTH: never hit; so does the padding beyond the frame (written
// once, runtime/passes/ssr/hiz.py).
//
// Depth (with u_classify 1): the pixel's class (ssr/classes.glsl), which the later SSR passes draw
// against; a pixel that sends the mirror ray also sets u_flags' mirror flag (the mip chain's
// dispatch, runtime/passes/ssr/mips.py). The class's turn of the surface per pixel: the larger of the
// normal's differences to its 2 x 2 quad's neighbours along x and y that are covered (the fine
// derivatives: no fetches).
//
// With REUSE 1 (reuse over frames, ssr/reuse.glsl; runtime/passes/ssr/reuse.py) a pixel of a class that
// sends rays takes the class's reused code (ssr/classes.glsl) where its history is valid (reusable()) and
// its phase is not this frame's; every pixel writes its key for the next frame (out_key: a colour output,
// which llvmpipe writes a SIMD group at a time, where image stores go lane by lane). A settled frame
// (FrameReuse.shortcut) does not run this pass: ssr/reuse_classes.frag.
#ifndef REUSE
#define REUSE 0
#endif
// HISTORY 0 (with REUSE 1): a frame without history (the first, or after a reset), where no pixel is reused
// (reusable() is false): the pass writes the keys only. A program of its own, since llvmpipe runs the checks
// behind a uniform branch on u_has_history under a lane mask all the same (docs/ssr-measurements.md, "The fixed
// overhead").
#ifndef HISTORY
#define HISTORY 1
#endif
// FOLLOW 1 (with REUSE): the frame's camera moved since the history's, and the full-resolution classes' results may
// follow the reflection (reusable_at with follow > 0); 0: the surface point's texel alone (a first frame, a still
// camera: llvmpipe runs both sides of a branch under a lane mask, so those frames take a program without it)
#ifndef FOLLOW
#define FOLLOW 0
#endif
#include "ssr/common.glsl"
#include "ssr/classes.glsl"
#if REUSE
#include "ssr/reuse.glsl"
#endif
// level 0 (RG32F: nearest, farthest), a colour output (after the key with REUSE 1)
#if REUSE
layout(location = 1) out vec4 out_hiz;
#else
layout(location = 0) out vec4 out_hiz;
#endif
layout(std430, binding = 0) buffer Flags { uint u_mirror_flag; };
uniform sampler2D u_position;   // RGBA32F world xyz, a = covered
uniform sampler2D u_normal;     // RGBA16F world unit normal
uniform sampler2D u_material;   // RGBA8 g = perceptual roughness
uniform mat4 u_view;            // world -> view
uniform vec2 u_ray_step;        // (2 / (W P00), 2 / (H P11)): d(eye ray D)/d(pixel) in view space; .y one
                                // pixel's footprint at unit depth (metres), the same-surface test's
uniform float u_min_fraction;   // lower clamp, fraction of the centre depth
uniform sampler2D u_back;       // R32F linear view depth of the second depth layer (0: nothing behind)
uniform int u_has_back;         // 0: no second layer, every surface is u_thickness thick
uniform float u_thickness;      // metres a surface extends behind itself where no back is known
uniform int u_classify;         // 1: write the class (depth) and the mirror flag
uniform float u_cutoff;         // the classes' thresholds (ssr/classes.glsl)
uniform float u_lobe_roughness;
uniform float u_half_roughness;
uniform float u_half_turn;
uniform float u_multi_turn;     // glossy pixels turning faster (x alpha, radians per pixel) are CLASS_MULTI,
uniform float u_fast_turn;      // ... or faster than this CLASS_MULTI_FAST
uniform float u_multi_lobe_px;  // glossy pixels whose alpha is below this x u_ray_step.y (a lobe that few pixels wide): CLASS_MULTI_FAST
uniform float u_same_normal_cos;  // ... normals within acos(this) (runtime/passes/ssr/hiz.SAME_NORMAL_COS)
#if REUSE
// the key, per pixel (ssr/reuse.glsl, key_class; age: the frames since the result was computed, < 16); written
// for this frame, read from the previous one's
layout(location = 0) out uvec4 out_key;
uniform usampler2D u_prev_key;
uniform vec3 u_eyes[16];        // the eyes of the frames before this one: u_eyes[a] a + 1 frames ago
uniform int u_has_history;      // 0: nothing to reuse (first frame, or reset)
uniform int u_period;           // the reuse period N (frames): each pixel traces at least once every N
uniform int u_phase;            // this frame's phase: the frame counter mod N
uniform float u_reuse_turn;     // a result is reused while the view direction turned by at most this x alpha
uniform vec3 u_eye;             // world eye (metres)
uniform int u_key_gap;          // frames from the one that wrote u_prev_key to the history's (> 0 after settled
                                // frames, which write none: the keys' points, classes and normals are this
                                // camera's, their ages are derived, key_age)

// The age of the result at the previous frame's texel q of class index `index` whose key says `stored`:
// the stored age, or after settled frames (u_key_gap > 0) the younger of the stored age carried over the gap
// and the frames since q's phase last came (settled frames trace every pixel at its phase and reuse it at the
// others, so one of the two is when it last traced).
uint key_age(uint stored, ivec2 q, uint index)
{
    if (u_key_gap == 0)
        return stored;
    int since_phase = ((u_phase - 1 - reuse_phase(q, index, u_period)) % u_period + u_period) % u_period;
    return min(stored + uint(u_key_gap), uint(since_phase));
}

#if FOLLOW
uniform sampler2D u_prev_hit;   // RGBA32F the history's ssr_hit: world xyz of the hit, a its confidence (0 miss)
uniform int u_reuse_follow_classes;  // bit i: class index i follows the reflection (never 3, half)
uniform float u_reuse_px;       // the tolerance of a followed result's hit, in pixels at the hit
uniform mat4 u_view_proj;       // this frame's camera: world -> clip
#endif

// The previous result at pixel p (world point x, unit normal n, class index index, alpha) may be reused at the
// texel q that reuse_source() gives with `follow` (0: the surface point's reprojection; else the reflection's
// virtual image's): q is of the same class, younger than N - 1 frames, and showed the same surface (its point
// within two footprints of p's tangent plane, normals within acos(u_same_normal_cos)); and its result is p's:
// - follow 0: the view direction at x turned by at most u_reuse_turn * alpha since that result was computed (the
//   eye then: u_eyes[age]);
// - else: where the history's hit h at q (u_prev_hit) is, p's ray finds it. A mirror ray (class index 1): h on
//   screen and visible now (as a fresh ray would find it), not by a silhouette (its 4 neighbours on its tangent
//   plane: a ray beside it may meet what is hidden), and p's ray meets h's tangent plane (this frame's G-buffer
//   at h's pixel) within u_reuse_px pixels of h. A lobe ray: its sample keeps its place in the lobe, h's
//   direction from x less p's mirror direction r within u_reuse_turn * alpha of h's direction from q's point x_q
//   less x_q's mirror direction r_q (from the history's eye). A miss at q, away from a reflected silhouette (q's
//   4 neighbours missed too): r within u_reuse_turn * alpha, or u_reuse_px pixels' angle, of r_q.
// age: the texel's.
bool reusable_at(vec3 x, vec3 n, uint index, float alpha, float footprint, int follow, out uint age)
{
    age = 0u;
    ivec2 q;
    if (!reuse_source(x, u_eye, follow, vec2(textureSize(u_position, 0)), q))
        return false;
    uvec4 key = texelFetch(u_prev_key, q, 0);
    age = key_age((key.w >> 3) & 15u, q, key_class(key));
    vec3 x_q = key_point(key);
    vec3 n_q = key_normal(key);
    bool same = key_class(key) == index && int(age) + 1 < u_period
        && same_surface(x, n, footprint, x_q, n_q, u_same_normal_cos);
    if (!same)
        return false;
#if FOLLOW
    if (follow == 0)
#endif
        return length(normalize(u_eye - x) - normalize(u_eyes[age] - x)) <= u_reuse_turn * alpha;
#if FOLLOW
    vec4 hit = texelFetch(u_prev_hit, q, 0);
    vec3 r = reflect(normalize(x - u_eye), n);
    vec3 r_q = reflect(normalize(x_q - u_eyes[0]), n_q);
    if (hit.a <= 0.0) {
        for (int k = 0; k < 4; ++k) {   // not by a reflected silhouette: q's neighbours missed too
            if (texelFetch(u_prev_ray_length, edge_neighbour(q, k, textureSize(u_position, 0)), 0).r > 0.0)
                return false;
        }
        return length(r - r_q) <= max(u_reuse_turn * alpha, u_reuse_px * u_ray_step.y);
    }
    if (index != 1u)
        return length((normalize(hit.xyz - x) - r) - (normalize(hit.xyz - x_q) - r_q)) <= u_reuse_turn * alpha;
    vec2 size = vec2(textureSize(u_position, 0));
    ivec2 p_h;
    vec2 s_h;
    if (!project_point(u_view_proj, vec4(hit.xyz, 1.0), size, p_h, s_h))
        return false;
    vec4 position_h = texelFetch(u_position, p_h, 0);
    vec3 n_h = normalize(texelFetch(u_normal, p_h, 0).xyz);
    float along = dot(r, n_h);
    float plane = 2.0 * u_ray_step.y * -(u_view * vec4(hit.xyz, 1.0)).z;  // two footprints at h
    if (position_h.a < 0.5 || abs(along) < 1e-4 || abs(dot(position_h.xyz - hit.xyz, n_h)) > plane)
        return false;
    for (int k = 0; k < 4; ++k) {   // h not by a silhouette (where a ray beside it may meet what is hidden)
        vec4 position_o = texelFetch(u_position, edge_neighbour(p_h, k, ivec2(size)), 0);
        if (position_o.a < 0.5 || abs(dot(position_o.xyz - hit.xyz, n_h)) > plane)
            return false;
    }
    float t = dot(hit.xyz - x, n_h) / along;
    ivec2 p_t;
    vec2 s_t;
    return t > 0.0 && project_point(u_view_proj, vec4(x + t * r, 1.0), size, p_t, s_t)
        && length(s_t - s_h) <= u_reuse_px;
#endif
}

// reusable_at() where the reflection is followed (u_reuse_follow > 0 for the classes of u_reuse_follow_classes;
// followed: true), else at the surface point's texel.
bool reusable(vec3 x, vec3 n, uint index, float alpha, float footprint, out uint age, out bool followed)
{
    followed = false;
    age = 0u;
    if (u_has_history == 0)
        return false;
#if FOLLOW
    if (u_reuse_follow > 0 && ((u_reuse_follow_classes >> index) & 1) != 0
            && reusable_at(x, n, index, alpha, footprint, u_reuse_follow, age)) {
        followed = true;
        return true;
    }
#endif
    return reusable_at(x, n, index, alpha, footprint, 0, age);
}
#endif

// How far the normal n of the surface at pixel p (world point x) turns toward a neighbour along the screen
// axis e that shows the same surface (within two footprints of the tangent plane, normals within
// acos(u_same_normal_cos)), 0 where none does: the quad's partner along e (dx, dn: the fine derivatives of the
// position and the normal along e; partner_background: it is background), or where that shows another
// surface the pixel on the other side (a flat surface's silhouette keeps its block's rays on its own side,
// which have its own lobe; a curved one's turns against its inner side).
float same_surface_turn(ivec2 p, ivec2 e, vec3 x, vec3 n, vec3 dx, vec3 dn, bool partner_background, float footprint)
{
    // the pair's difference is the same on both of its pixels: toward the partner, + on the even pixel
    float toward = (dot(vec2(p & e), vec2(1.0)) == 0.0) ? 1.0 : -1.0;
    vec3 n_e = n + toward * dn;
    if (!partner_background && abs(dot(toward * dx, n)) <= 2.0 * footprint
            && dot(n_e, n) >= u_same_normal_cos * length(n_e))
        return length(n_e - n);
    ivec2 q = p - int(toward) * e;
    if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, textureSize(u_position, 0))))
        return 0.0;
    vec4 position_q = texelFetch(u_position, q, 0);
    n_e = normalize(texelFetch(u_normal, q, 0).xyz);
    bool same = position_q.a > 0.5 && same_surface(x, n, footprint, position_q.xyz, n_e, u_same_normal_cos);
    return same ? length(n_e - n) : 0.0;
}

void main()
{
    ivec2 p = ivec2(gl_FragCoord.xy);
    float depth = BACKGROUND_DEPTH;
    float far = 0.0;                // background: nothing to pass behind
    vec4 position = texelFetch(u_position, p, 0);
    vec3 n = normalize(texelFetch(u_normal, p, 0).xyz);
    // radians per pixel: the normal's differences to the quad's neighbours along x and y (large across
    // a silhouette against another surface; a neighbour on the background does not count. Measured:
    // not counting the other surfaces either, as the resolve does, made the curved receivers'
    // silhouettes 0.1-0.3 points worse, docs/ssr-measurements.md)
    bvec2 background = notEqual(vec2(dFdxFine(position.a), dFdyFine(position.a)), vec2(0.0));
    float turn = max(background.x ? 0.0 : length(dFdxFine(n)), background.y ? 0.0 : length(dFdyFine(n)));
    // the multi classes' turn: against the neighbours that show the same surface (same_surface_turn)
    float footprint = u_ray_step.y * -(u_view * vec4(position.xyz, 1.0)).z;
    float same_turn = position.a > 0.5
        ? max(same_surface_turn(p, ivec2(1, 0), position.xyz, n, dFdxFine(position.xyz), dFdxFine(n), background.x,
                                footprint),
              same_surface_turn(p, ivec2(0, 1), position.xyz, n, dFdyFine(position.xyz), dFdyFine(n), background.y,
                                footprint))
        : 0.0;
    if (position.a > 0.5) {
        vec3 pv = (u_view * vec4(position.xyz, 1.0)).xyz;
        vec3 nv = mat3(u_view) * n;
        float zc = -pv.z;
        float pn = dot(pv, nv);
        float spread = abs(pn) > 1e-12
            ? 0.5 * (abs(u_ray_step.x * nv.x) + abs(u_ray_step.y * nv.y)) / abs(pn) : 0.0;
        depth = max(1.0 / (1.0 / zc + spread), u_min_fraction * zc);
        float inv_far = 1.0 / zc - spread;
        far = inv_far > 1.0 / (zc / u_min_fraction) ? 1.0 / inv_far : zc / u_min_fraction;
        float back = u_has_back != 0 ? texelFetch(u_back, p, 0).r : 0.0;
        far = back > zc ? max(far, back) : far + u_thickness;
    }
    out_hiz = vec4(depth, far, 0.0, 0.0);
    float code = CLASS_NONE;
    if (u_classify != 0) {
        float roughness = texelFetch(u_material, p, 0).g;
        code = pixel_class(position.a > 0.5, roughness, turn, u_cutoff, u_lobe_roughness,
                           u_half_roughness, u_half_turn, same_turn, u_multi_turn, u_fast_turn, u_ray_step.y,
                           u_multi_lobe_px);
#if REUSE
        uint index = class_index(code);
        uint age = 0u;
        bool followed = false;
#if HISTORY
        int phase = reuse_phase(p, index, u_period);  // a half-resolution pixel its texel's
        uint prev_age;
        if (index != 0u && phase != u_phase
                && reusable(position.xyz, n, index, roughness * roughness, footprint, prev_age, followed)) {
            code = reused_code(index);
            age = prev_age + 1u;
        }
#endif
        uvec2 e = uvec2(round((oct_encode(n) * 0.5 + 0.5) * 4095.0));
        out_key = uvec4(floatBitsToUint(position.xyz), index | (age << 3) | (e.x << 7) | (e.y << 19)
                                                       | (uint(followed) << 31));
#endif
        if (code == CLASS_MIRROR)
            u_mirror_flag = 1u;     // the same value from every writer: no atomics needed
    }
    gl_FragDepth = code;
}
