#version 450 core
// Screen-space reflection trace (docs/ssr.md, "Trace"): per pixel of class CLASS_MIRROR or
// CLASS_GLOSSY (the pass draws against the class buffer, ssr/classes.glsl) one ray: the mirror ray,
// or where roughness >= u_lobe_roughness (LOBE 1) one GGX lobe ray (outputs 0-2 describe it;
// outputs 3-4 keep it for the composite's resolve). With HALF 1, the half-resolution pass: per texel
// whose 2 x 2 block holds a CLASS_HALF pixel, the lobe ray of one of them (half_pixel()), for the
// composite's resolve (images 0-3, at the texel's place: its fragments are laid out sample-major
// within tiles, ssr/half_layout.glsl).
// With MULTI 1, the multi pass (classes CLASS_MULTI and
// CLASS_MULTI_FAST: glossy pixels whose surface turns fast, runtime/passes/ssr/multi.py): u_pixel_rays lobe
// rays a pixel (pixel_sample_k), the first written as a glossy pixel's one (outputs 0-4, which the
// neighbours' resolve reuses), and the sums of the resolve over all of them (outputs 5-6: the pixel's own
// rays, which only its own resolve reads); a pixel none of whose first u_miss_stop rays hit stops there.
//
// Ray: from the G-buffer position p along a direction (the mirror ray: R = reflect(-V, N), V toward
// the eye, N the G-buffer normal), u_max_distance metres long, clipped at the near plane. It is
// marched in screen space (GL window pixels, y up) with perspective-correct depth: with k = 1/w
// linear along the projected segment, the ray's linear view depth at parameter t in [0, 1] is
// 1 / mix(k0, k1, t) and its view-space point mix(p0 k0, p1 k1, t) / mix(k0, k1, t).
// The scene is the Hi-Z pyramid (level 0: the nearest and farthest depth of each pixel's tangent
// plane over the pixel, hiz_level0.frag; min / max of each 2x2 above) and, per pixel, its surface:
// G-buffer position and normal, and its curvature (computed where classify() asks: ssr/curvature.glsl).
//
// TRACE_HIZ 1: hierarchical traversal (cell by cell: after a cell the ray passes entirely in front
//   of, or entirely behind its farthest depth (the backs of the second depth layer, else the
//   thickness behind the surface: hiz_level0.frag), one level up (HIZ_ALIGNED_CLIMB 1: as many as the
//   cell's exit is a boundary of, at most HIZ_UP_LEVELS, trace.py, else on to the next cell); one level down where it may
//   cross a surface, advancing to where it crosses the cell's nearest depth). At level 0 the pixel
//   the ray is in is tested: in_front() inside the walk, classify() outside it (the walk stops at
//   each candidate, so the rays of a SIMD group run classify() together). After a passed pixel the
//   walk goes on at level 0, at least 1 + u_hiz_stride_per_roughness * roughness pixels further
//   for the rays that make a rough pixel's reflection (the step grows with roughness; a crossing
//   skipped by the stride is still found from the next pixel on the same surface: u_plane_px
//   grows to the stride).
// TRACE_HIZ 0: linear march (McGuire & Mara 2014): fixed stride in pixels, at least
//   1 + 3 roughness / cutoff and at least the clipped screen length / u_steps; from the last sample
//   in front of the Hi-Z level-0 depth (binary search for the first one not in front) to the
//   sample, every pixel along the ray is tested with classify().
//
// classify(): pixel c, the ray inside it on [t_in, t_out]; c's surface from the G-buffer (P_c, n_c;
// n_c faces the eye) — "the hit must be the visible surface at its pixel":
//   - in front of c's tangent plane over the whole pixel: PASS (march on);
//   - c on the start's own surface within u_self_px pixels of the start: PASS (self-hit);
//   - c curved (its normal turns more than u_min_turn per pixel against its same-surface
//     neighbours; curvature() along the ray's screen direction): the ray meets c's osculating
//     sphere (centre P_c - n_c / kappa). Its first intersection x, if it projects within
//     u_plane_px of c's square, is the hit when x is on the sphere's side facing the eye; when it
//     is on the far side the ray runs into the object's hidden side (the underside of a ball next
//     to its contact with the floor): BLOCK. A ray beside the sphere and in front of c: PASS;
//   - c flat: the ray's crossing of c's tangent plane is the hit if it lies inside c's square,
//     up to u_edge_px beyond it (the edge of a face lies between two pixel centres), or up to
//     u_plane_px beyond it into a neighbour showing the same surface (on c's plane, normals within
//     acos(u_same_normal_cos)) or the facet beyond a crease of it, on c's side of that facet's plane
//     (visible_crossing()); inside c's square a flat facet beyond a convex crease ends c's face too, and the
//     ray beyond it hits that facet where it enters its plane (crossing_beyond_crease());
//   - otherwise the ray is behind c's surface, having come through a depth discontinuity: PASS if
//     it is behind c's back (the second depth layer) or, where none is known, more than u_thickness
//     behind c's depth, or more than a footprint in front of c's depth across the pixel (behind only the
//     plane's extension toward the eye), else BLOCK: it runs into geometry the depth buffer does not show; the ray
//     stops as a miss.
// Rays leaving the screen (t beyond the frame) or u_max_distance miss.
// Confidence = edge fade (linear over u_edge_fade of the frame width/height from each border)
// x distance fade (last 10 % of u_max_distance).
//
// Lobe ray (LOBE 1; docs/ssr.md, "Glossy rays and the resolve"): one direction L from the split
// sum's lobe (GGX half vectors with N = V = the cube's lookup axis, restricted to L.axis > 0), the
// pixel's point of the 16-point set of its 4 x 4 block (lobe.glsl: pixel_sample), traced like the
// mirror ray; directions below the surface (L.N <= 0) are not traced (the cube stands there). Lobe
// rays fade out over u_lobe_edge_fade of the frame (the lobe itself spreads the frame's edge).
//
// Outputs: 0 ssr = (lit bilinear at the hit's screen point, re-shaded toward the ray with TOWARD_RAY 1:
// toward_ray(), confidence); 1 ssr_hit = (world point of
// the hit: on the hit pixel's tangent plane or osculating sphere, confidence); 2 ray = world distance
// from p to the hit (0 on a miss); on glossy pixels 3 sample_ray = (hit point, density) or (direction,
// -density) on a miss, 4 sample_value = (A (lit at the hit - env along L), A); 0 elsewhere.
#include "ssr/common.glsl"
#include "ssr/classes.glsl"
#include "ssr/curvature.glsl"
#include "lighting/brdf.glsl"
#include "lighting/ibl.glsl"
#if LOBE
#include "ssr/lobe.glsl"
#endif
#ifndef LIGHTS
#define LIGHTS 0
#endif
#if LIGHTS > 0
#include "common/light.glsl"
#include "lighting/direct_light.glsl"
#endif

uniform sampler2D u_position;   // RGBA32F world xyz, a covered
uniform sampler2D u_normal;     // RGBA16F world unit normal facing the camera
uniform sampler2D u_material;   // RGBA8 g = perceptual roughness
uniform sampler2D u_lit;        // RGBA32F lit radiance (ssr_source)
uniform sampler2D u_env_specular;  // RGBA32F the environment's specular term of lit (toward the camera)
uniform sampler2D u_albedo;     // RGBA16F linear base colour
uniform sampler2D u_brdf_lut;   // RG split-sum (A, B) (with an environment)
uniform sampler2D u_brdf_moments;  // RG (A_avg, B_avg) per roughness (the lighting's: the environment's or its own)
uniform samplerCube u_irradiance;  // E / pi (with an environment)
uniform sampler2D u_hiz;        // RG32F (nearest, farthest) linear view depth pyramid
uniform int u_hiz_levels;
uniform mat4 u_view;            // world -> view
uniform mat4 u_proj;            // view -> clip
uniform vec3 u_eye;
uniform vec2 u_size;            // frame (W, H)
uniform float u_near;
uniform float u_cutoff;
uniform float u_max_distance;
uniform int u_steps;
uniform float u_thickness;      // metres a surface extends behind its centre depth where no back is known
uniform sampler2D u_back;       // R32F the second depth layer's linear view depth (0: nothing behind)
uniform int u_has_back;
uniform float u_edge_fade;      // fraction of W (left/right) and H (top/bottom)
uniform float u_self_px;        // crossings closer than this to the start (pixels) are self-hits
uniform float u_plane_px;       // a crossing before the hit pixel may lie this many pixels from it
uniform float u_min_turn;       // surfaces whose normal turns more than this per pixel (radians) are curved
uniform float u_edge_px;        // a crossing this close to the hit pixel's square counts (sub-pixel edges)
uniform float u_same_normal_cos;  // neighbours on the same surface: normals at least this close
uniform float u_hiz_stride_per_roughness;  // Hi-Z level-0 stride = 1 + roughness * this pixels
uniform samplerCube u_specular; // the environment's prefiltered cube (what a hit replaces; the hit's re-shading)
uniform int u_has_environment;
uniform int u_specular_levels;
uniform float u_environment_intensity;
uniform vec3 u_ambient;         // the uniform environment without a cube
uniform int u_dominant_direction;  // 1: the cube is looked up along the specular dominant direction (as the lighting)
#if LIGHTS > 0
// The scene's lights (LIGHTS of them), for the re-shade of a hit toward its ray: the first u_light_count hold
// those that can reach the frame (runtime/passes/ssr/trace.py), as lighting/direct.frag's uniforms of one light
// (light_uniforms), with their visibility (the shadow pass's visibility:<light>, R32F, 1 lit .. 0 shadowed).
uniform int u_light_count;
uniform float u_light_cone;     // a ray's cone (radians) per alpha of its receiver, over which a highlight is averaged
uniform sampler2D u_direct;     // RGBA32F the lights' term of lit (toward the camera), read bilinear as lit
uniform vec4 u_lights[LIGHTS];
uniform vec3 u_light_radiance[LIGHTS];
uniform vec3 u_spot_direction[LIGHTS];
uniform vec2 u_spot_cone[LIGHTS];
uniform float u_light_range[LIGHTS];
uniform sampler2D u_light_visibility[LIGHTS];
#endif
#if LOBE
uniform float u_lobe_roughness; // pixels at or above it send a lobe ray (not the mirror ray)
uniform float u_lobe_edge_fade; // the lobe rays' edge fade (fraction of W / H)
uniform vec2 u_sample_shift;    // every lobe sample's point moved by this, mod 1 (0: the fixed set; accumulation)
#endif
#ifndef MULTI
#define MULTI 0
#endif
#if MULTI
uniform int u_pixel_rays;       // lobe rays a pixel of the class drawn (1-16: pixel_sample_k)
uniform int u_miss_stop;        // a pixel none of whose first this many rays hit traces no more (0: never)
uniform float u_wide_roughness; // a pixel of at least this roughness sends u_wide_rays instead (multi.py, WIDE)
uniform int u_wide_rays;
#endif
#if HALF
uniform sampler2D u_classes;    // the frame's class buffer (depth, read without comparison: ssr/classes.glsl)
uniform sampler2D u_half_tiles; // the tiles laid out sample-major (ssr/half_layout.glsl, classes_tiles.frag)
#endif

#if HALF
// The half-resolution pass (one texel per 2 x 2 pixels): the lobe ray of one pixel of the block. Its
// fragments are laid out sample-major within tiles (ssr/half_layout.glsl: fragment f traces texel
// half_texel_of_fragment(f), against a class buffer laid out alike); each writes its texel's own place
// of the targets (imageStore, after the early depth test against the class buffer).
#include "ssr/half_layout.glsl"
layout(early_fragment_tests) in;
layout(rgba32ui, binding = 0) uniform writeonly uimage2D u_key_image;
layout(rgba32f, binding = 1) uniform writeonly image2D u_ray_image;
layout(rgba32f, binding = 2) uniform writeonly image2D u_value_image;
layout(r16f, binding = 3) uniform writeonly image2D u_hits_image;
uvec4 out_key;          // the traced pixel: (world xyz bits, packSnorm2x16(oct normal))
vec4 out_sample_ray;    // hit: (world hit point, density); miss: (direction, -density)
vec4 out_sample_value;  // (A (lit at the hit - environment along the ray), A)
float out_hits;         // 1 where the ray hit something (A > 0), else 0
#else
layout(location = 0) out vec4 out_ssr;
layout(location = 1) out vec4 out_hit;
layout(location = 2) out float out_ray;
#if LOBE
layout(location = 3) out vec4 out_sample_ray;    // hit: (world hit point, density); miss: (direction, -density)
layout(location = 4) out vec4 out_sample_value;  // (A (lit at the hit - environment along the ray), A)
#endif
#if MULTI
layout(location = 5) out vec4 out_multi_sum;     // sum over the pixel's rays of w (A (lit - env), A) ...
layout(location = 6) out float out_multi_weight; // ... and of w (lobe.glsl: tap_weight from the pixel)
#endif
#endif

vec2 g_s0, g_ds;
float g_k0, g_dk, g_k1;
float g_plane_px;                   // u_plane_px, or the ray's Hi-Z stride where that is longer
vec3 g_p0v, g_p1v;
vec3 g_p1w;                         // the segment's far end, world (its near end: g_start_p)
ivec2 g_start_pixel;                // the ray's own pixel, its G-buffer point, normal and view depth
vec3 g_start_p, g_start_n, g_r;
float g_start_depth;

float ray_depth(float t) { return 1.0 / (g_k0 + t * g_dk); }
vec2 ray_screen(float t) { return g_s0 + t * g_ds; }
vec3 ray_view(float t) { return mix(g_p0v * g_k0, g_p1v * g_k1, t) / (g_k0 + t * g_dk); }
vec3 world_point(float t) { return g_start_p + g_r * length(ray_view(t) - g_p0v); }
ivec2 ray_pixel(float t) { return clamp(ivec2(floor(ray_screen(t))), ivec2(0), ivec2(u_size) - 1); }
float scene_depth(ivec2 c) { return texelFetch(u_hiz, c, 0).r; }
float footprint(float depth) { return depth / (u_proj[1][1] * 0.5 * u_size.y); }  // one pixel, metres

// Per screen axis, the t at which the ray leaves the cell `cell` (index) of `size` pixels a side: exit_side 1
// where the ray runs toward +, inv_ds 1 / g_ds, no_axis 1e30 on an axis the ray does not move along (else 0).
vec2 exit_axes(vec2 cell, float size, vec2 exit_side, vec2 inv_ds, vec2 no_axis)
{
    return ((cell + exit_side) * size - g_s0) * inv_ds + no_axis;
}

// [t_in, t_out] of the ray inside the square [lo, lo + size)^2 (screen pixels).
vec2 cell_range(vec2 lo, float size)
{
    float t_in = -1e30, t_out = 1e30;
    for (int a = 0; a < 2; ++a) {
        if (g_ds[a] != 0.0) {
            float ta = (lo[a] - g_s0[a]) / g_ds[a], tb = (lo[a] + size - g_s0[a]) / g_ds[a];
            t_in = max(t_in, min(ta, tb));
            t_out = min(t_out, max(ta, tb));
        }
    }
    return vec2(t_in, t_out);
}

// Does the crossing at screen point s (world point x) of c's tangent plane lie on c's visible surface?
// Per axis, toward the neighbour q the crossing leans to:
//   - q shows the same surface (on c's plane, normals close): up to u_plane_px outside c's square;
//   - q shows the facet beyond a crease of c's surface (each pixel's point within CREASE_FOOTPRINTS
//     footprints of the other's plane, on the same side of it as the other is of its own: both in front,
//     a concave corner such as a box standing on the floor, or both behind, a convex edge): the edge is
//     where the two planes meet, and a crossing on c's side of q's plane is on c's face up to u_plane_px
//     outside c's square (the foot of a box's face at its floor contact, whose pixel shows the floor);
//   - else (a silhouette, or a crossing beyond the crease): up to u_edge_px outside c's square (the edge
//     lies somewhere between the two pixel centres);
//   - a crossing beyond a crease (on the far side of q's plane from c) is off c's face: outside c's square at
//     any crease, inside it at a convex one (c behind q's plane: the edge may cross the pixel); where q is flat
//     crossing_beyond_crease() then looks for the hit on q's face.
const float CREASE_FOOTPRINTS = 3.0;
const float CREASE_HIT_PX = 1.5;  // crossing_beyond_crease(): the hit on q's face lies this close to c's square
const float SILHOUETTE_FIT_PX = 0.05;
// How the surface at q (point p_q, normal n_q) relates to c's: SAME_SURFACE (on c's tangent plane, normals
// close), CREASE (each point within CREASE_FOOTPRINTS footprints of the other's plane, on matching sides of it:
// the facet beyond a crease), else OTHER_SURFACE; side_c: c's point from q's plane.
const int OTHER_SURFACE = 0, SAME_SURFACE = 1, CREASE = 2;
int surface_relation(vec3 p_c, vec3 n_c, vec3 p_q, vec3 n_q, float footprint_c, out float side_c)
{
    float side_q = dot(p_q - p_c, n_c);          // q's point from c's plane
    side_c = dot(p_c - p_q, n_q);
    if (same_surface(p_c, n_c, footprint_c, p_q, n_q, u_same_normal_cos))
        return SAME_SURFACE;
    return abs(side_q) <= CREASE_FOOTPRINTS * footprint_c && abs(side_c) <= CREASE_FOOTPRINTS * footprint_c
           && side_q * side_c > 1e-6 * footprint_c * footprint_c ? CREASE : OTHER_SURFACE;
}

// Does q continue c's surface for the silhouette fit of visible_crossing()? Yes where it shows the same
// surface or the facet beyond a crease, and where it shows another surface no farther from the eye than c
// (an occluder or a neighbour in front says nothing about where c's surface ends); no for the background and
// for surfaces behind c (a silhouette of c's object).
bool continues(ivec2 q, vec3 p_c, vec3 n_c, float footprint_c)
{
    if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, ivec2(u_size))))
        return false;
    vec4 p_q = texelFetch(u_position, q, 0);
    if (p_q.a < 0.5)
        return false;
    float side_c;
    return surface_relation(p_c, n_c, p_q.xyz, normalize(texelFetch(u_normal, q, 0).xyz), footprint_c, side_c)
               != OTHER_SURFACE
           || distance(p_q.xyz, u_eye) <= distance(p_c, u_eye) + CREASE_FOOTPRINTS * footprint_c;
}

vec2 screen_of(vec3 x)
{
    vec4 h = u_proj * (u_view * vec4(x, 1.0));
    return (h.xy / h.w * 0.5 + 0.5) * u_size;
}

// A crossing of c's plane beyond the crease with q's facet (p_q, n_q) is off c's face; the ray then meets q's
// facet where it enters q's plane, if that point lies on q's side of c's plane (the part of q's plane that is
// q's face, a box's edge seen nearly edge-on, whose pixels alternate between its two faces) within CREASE_HIT_PX
// of c's centre; else it passes the edge (or runs under it) and the crossing is no hit. On a hit x, n_x, pixel_x
// become q's.
bool crossing_beyond_crease(ivec2 c, vec3 p_c, vec3 n_c, vec3 p_q, vec3 n_q, ivec2 q, inout vec3 x,
                            inout vec3 n_x, inout ivec2 pixel_x)
{
    float approach = dot(g_r, n_q);
    if (approach >= 0.0)
        return false;                               // leaving q's plane toward the eye's side: it passes the edge
    float u = dot(p_q - g_start_p, n_q) / approach;
    vec3 x_q = g_start_p + g_r * u;
    vec2 o_q = screen_of(x_q) - (vec2(c) + 0.5);
    if (u <= 0.0 || dot(x_q - p_c, n_c) * dot(p_q - p_c, n_c) <= 0.0 || max(abs(o_q.x), abs(o_q.y)) > CREASE_HIT_PX)
        return false;
    x = x_q;
    n_x = n_q;
    pixel_x = q;
    return true;
}

bool visible_crossing(ivec2 c, vec3 p_c, vec3 n_c, float depth_c, vec2 s, inout vec3 x, out vec3 n_x,
                      out ivec2 pixel_x)
{
    n_x = n_c;
    pixel_x = c;
    vec2 o = s - (vec2(c) + 0.5);
    if (max(abs(o.x), abs(o.y)) > 0.5 + g_plane_px)
        return false;
    float footprint_c = footprint(depth_c);
    // The silhouette at sub-pixel precision (since issue 18's second pass): where some of c's 3 x 3 neighbours
    // do not continue its surface (continues()), the edge is taken as a line across the block, its outward
    // normal g the sum of those neighbours' offsets, its distance from c's centre midway between the farthest
    // centre along g that continues (c's own at least) and the nearest one ahead that does not; a crossing
    // within c's square (+ u_edge_px) more than SILHOUETTE_FIT_PX beyond that line is off the surface.
    if (max(abs(o.x), abs(o.y)) <= 0.5 + u_edge_px) {
        vec2 g = vec2(0.0);
        bool cont[9];
        for (int k = 0; k < 9; ++k) {
            ivec2 off = ivec2(k % 3 - 1, k / 3 - 1);
            cont[k] = k == 4 || continues(c + off, p_c, n_c, footprint_c);
            if (!cont[k])
                g += vec2(off);
        }
        if (dot(g, g) > 0.0) {
            vec2 gn = normalize(g);
            float d_in = 0.0, d_out = 2.0;
            for (int k = 0; k < 9; ++k) {
                float t = dot(vec2(k % 3 - 1, k / 3 - 1), gn);
                if (cont[k])
                    d_in = max(d_in, t);
                else if (t > 0.01)
                    d_out = min(d_out, t);
            }
            if (dot(o, gn) > 0.5 * (d_in + d_out) + SILHOUETTE_FIT_PX)
                return false;
        }
    }
    for (int a = 0; a < 2; ++a) {
        // inside c's square (+ u_edge_px) only a convex crease ends c's face (side_c < 0: c behind q's plane):
        // the edge, where the two planes meet, may cross the pixel (a box's face ends a fraction of a pixel
        // from c's centre, and a ray passing just beyond the edge crosses c's plane inside c's square). A
        // concave one is left alone there: a curved neighbour's tangent plane (a ball's foot on the floor)
        // does not bound c's face, and the glossy bins of the curved receivers moved by up to 0.3 points
        bool inside = abs(o[a]) <= 0.5 + u_edge_px;
        ivec2 step = ivec2(0);
        step[a] = o[a] > 0.0 ? 1 : -1;
        ivec2 q = c + step;
        if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, ivec2(u_size)))) {
            if (inside)
                continue;
            return false;
        }
        vec4 p_q = texelFetch(u_position, q, 0);
        if (p_q.a < 0.5) {
            if (inside)
                continue;
            return false;                           // background beyond: a silhouette
        }
        vec3 n_q = normalize(texelFetch(u_normal, q, 0).xyz);
        float side_c;                               // c's point from q's plane
        int relation = surface_relation(p_c, n_c, p_q.xyz, n_q, footprint_c, side_c);
        if (relation == SAME_SURFACE)
            continue;                               // the same surface
        if (relation == CREASE && dot(x - p_q.xyz, n_q) * side_c <= 0.0) {  // beyond the crease
            if (inside && side_c >= 0.0)
                continue;                           // a concave crease inside c's square: left alone
            // q's plane bounds c's face where q is flat; a curved q's tangent plane does not (a cylinder's rim)
            float footprint_q = footprint(-(u_view * vec4(p_q.xyz, 1.0)).z);
            float shown;
            if (abs(axis_curvature(u_position, u_normal, ivec2(u_size), q, step, p_q.xyz, n_q, footprint_q,
                                   u_same_normal_cos, shown)) * footprint_q <= u_min_turn)
                return crossing_beyond_crease(c, p_c, n_c, p_q.xyz, n_q, q, x, n_x, pixel_x);
            if (inside)
                continue;
            return false;
        }
        if (relation != CREASE && !inside)
            return false;                           // a silhouette
    }
    return true;
}

// Normal curvature of c's surface (1/m, > 0 convex) along the ray's dominant screen axis, from the
// two neighbours on that axis that show the same surface (ssr/curvature.glsl), or along the other axis
// where neither does (a ball's limb pixel, whose tangent plane alone would take it for flat). Computed here, for
// the candidates that reach it, rather than for every pixel in the Hi-Z pass (docs/ssr-measurements.md, "Cost").
// p_c, n_c, depth_c: c's point, unit normal and view depth, as classify() has fetched them.
float curvature(ivec2 c, vec3 p_c, vec3 n_c, float depth_c)
{
    // the other axis in a do-while that leaves at its end: a SIMD group none of whose lanes needs it runs one
    // body (docs/llvmpipe.md)
    ivec2 step = abs(g_ds.x) >= abs(g_ds.y) ? ivec2(1, 0) : ivec2(0, 1);
    float kappa, shown;
    int axis = 0;
    do {
        kappa = axis_curvature(u_position, u_normal, ivec2(u_size), c, step, p_c, n_c, footprint(depth_c),
                               u_same_normal_cos, shown);
        step = step.yx;
    } while (shown == 0.0 && ++axis < 2);
    return kappa;
}

// classify()'s first test alone: the ray is in front of c's tangent plane over the whole pixel
// (or c is background). In world space (the segment's ends g_start_p, g_p1w): the view transform is
// rigid, so the distances to the plane are those classify() takes in view space, without transforming
// c's point and normal at each level-0 step of the walk.
bool in_front(ivec2 c, float t_in, float t_out)
{
    vec4 pc = texelFetch(u_position, c, 0);
    if (pc.a < 0.5)
        return true;
    vec3 nc = texelFetch(u_normal, c, 0).xyz;
    float a0 = dot(g_start_p - pc.xyz, nc) * g_k0;
    float a1 = dot(g_p1w - pc.xyz, nc) * g_k1;
    return mix(a0, a1, t_in) >= 0.0 && mix(a0, a1, t_out) >= 0.0;
}

const int ACCEPT = 0, PASS = 1, BLOCK = 2;
vec3 g_hit_point;   // the accepted hit (world)
vec3 g_hit_normal;  // its surface normal: the osculating sphere's at the point, or the flat pixel's
ivec2 g_hit_pixel;  // the pixel whose surface it lies on (classify()'s c; the point may project onto a neighbour)
float g_hit_curvature;  // the osculating sphere's 1 / radius (1/m) at a curved hit, 0 at a flat one
#ifdef DEBUG
// Instrumentation (define DEBUG; docs/ssr-measurements.md's counts): output 3 becomes (last verdict: 0 none,
// 1 hit, 2 behind, 5 hidden side; classify() calls; the verdict's pixel y; walk iterations), summed
// over the pixel's rays.
vec4 g_debug;   // (reason, c.x, c.y, -) of the verdict that ended the ray
float g_iterations = 0.0;  // summed over the pixel's rays
float g_classify = 0.0;    // classify() calls, summed
#endif

int classify(ivec2 c, float t_in, float t_out)
{
    vec4 pc = texelFetch(u_position, c, 0);
    if (pc.a < 0.5)
        return PASS;
    vec3 pcv = (u_view * vec4(pc.xyz, 1.0)).xyz;
    float depth_c = -pcv.z;
    vec3 n_c = normalize(texelFetch(u_normal, c, 0).xyz);
    vec3 ncv = mat3(u_view) * n_c;
    // signed distance to the plane (positive on the eye's side) times k: linear in t
    float a0 = dot(g_p0v - pcv, ncv) * g_k0;
    float a1 = dot(g_p1v - pcv, ncv) * g_k1;
    float f_in = mix(a0, a1, t_in), f_out = mix(a0, a1, t_out);
    if (f_in >= 0.0 && f_out >= 0.0)
        return PASS;                                // in front of the tangent plane across the pixel
    ivec2 ds = abs(c - g_start_pixel);
    if (float(max(ds.x, ds.y)) <= u_self_px
            && same_surface(g_start_p, g_start_n, footprint(g_start_depth), pc.xyz, n_c, u_same_normal_cos))
        return PASS;                                // the start's own surface, next to it
    float t_plane = a1 < a0 ? a0 / (a0 - a1) : -1.0;
    bool crossing = false;
    bool hidden = false;
    ivec2 hit_pixel = c;
    float kappa = curvature(c, pc.xyz, n_c, depth_c);
    if (kappa * footprint(depth_c) > u_min_turn) {
        // curved (convex): the osculating sphere, centre p_c - n_c / kappa
        vec3 centre = pc.xyz - n_c / kappa;
        vec3 oc = g_start_p - centre;
        float b = dot(g_r, oc);
        float disc = b * b - (dot(oc, oc) - 1.0 / (kappa * kappa));
        if (disc >= 0.0) {
            float u = -b - sqrt(disc);
            if (u > 0.0) {
                vec3 x = g_start_p + g_r * u;
                vec2 o = abs(screen_of(x) - (vec2(c) + 0.5));
                if (max(o.x, o.y) <= 0.5 + g_plane_px) {
                    if (dot(x - centre, u_eye - x) > 0.0) {
                        crossing = true;            // the sphere's visible side
                        g_hit_point = x;
                        g_hit_normal = normalize(x - centre);
                        g_hit_curvature = kappa;
                    } else {
                        hidden = true;              // its hidden side: the object's back or underside
                    }
                }
            }
        }
        if (!crossing && !hidden && ray_depth(0.5 * (t_in + t_out)) < depth_c)
            return PASS;                            // beside the sphere, in front of the surface
    } else {
        vec3 x = world_point(max(t_plane, 0.0));
        vec3 n_x;
        crossing = t_plane >= 0.0 && visible_crossing(c, pc.xyz, n_c, depth_c, ray_screen(t_plane), x, n_x, hit_pixel);
        if (crossing) {
            g_hit_point = x;
            g_hit_normal = n_x;
            g_hit_curvature = 0.0;
        }
    }
    if (hidden) {
#ifdef DEBUG
        g_debug = vec4(5.0, vec2(c), 0.0);
#endif
        return BLOCK;
    }
    if (!crossing) {                                // behind the surface: through a discontinuity
#ifdef DEBUG
        g_debug = vec4(2.0, vec2(c), 0.0);
#endif
        // beyond c's back (the second depth layer) or, where none is known, more than the thickness
        // behind c's centre depth: it passed behind. In front of c's centre depth across the pixel (by more
        // than one footprint: a margin that keeps thin_slab/main's precision) it is
        // behind only the extension of c's tangent plane toward the eye, which a surface seen at grazing
        // makes long: c's surface is taken to lie at or behind its depth (the thickness model), so the ray
        // passes in front of it (a 4 cm shelf a pixel tall: rays over its front edge were blocked)
        float back = u_has_back != 0 ? texelFetch(u_back, c, 0).r : 0.0;
        float limit = back > depth_c ? back : depth_c + u_thickness;
        float z_in = ray_depth(t_in), z_out = ray_depth(t_out);
        if (max(z_in, z_out) < depth_c - footprint(depth_c))
            return PASS;    // in front of c's depth (by a footprint), behind only its plane's extension (above)
        return min(z_in, z_out) > limit ? PASS : BLOCK;
    }
#ifdef DEBUG
    g_debug = vec4(1.0, vec2(c), 0.0);
#endif
    g_hit_pixel = hit_pixel;
    return ACCEPT;
}

// Trace one ray from world point p (view point p0) along world direction r; stride_px the linear
// march's least stride, hiz_stride_px the Hi-Z walk's at level 0. Returns true on a hit: world
// point, screen point, distance.
bool trace(vec3 p, vec3 p0, vec3 r, float stride_px, float hiz_stride_px, out vec3 hit_point,
           out vec2 hit_screen,
           out float hit_distance)
{
    hit_point = vec3(0.0);
    hit_screen = vec2(0.0);
    hit_distance = 0.0;
    vec3 dir = normalize(mat3(u_view) * r);
    float len = u_max_distance;
    if (p0.z + dir.z * len > -u_near)
        len = (-u_near - p0.z) / dir.z * 0.999;    // toward the camera: stop at the near plane
    if (len <= 0.0)
        return false;
    vec3 p1 = p0 + dir * len;
    vec4 h0 = u_proj * vec4(p0, 1.0);
    vec4 h1 = u_proj * vec4(p1, 1.0);
    g_p0v = p0;
    g_p1v = p1;
    g_p1w = p + r * len;
    g_r = r;
    g_k0 = 1.0 / h0.w;
    g_k1 = 1.0 / h1.w;
    g_dk = g_k1 - g_k0;
    g_s0 = (h0.xy * g_k0 * 0.5 + 0.5) * u_size;
    vec2 s1 = (h1.xy * g_k1 * 0.5 + 0.5) * u_size;
    g_ds = s1 - g_s0;
    float px_len = length(g_ds);
    if (px_len < 1.0)
        return false;                               // along the view axis: screen space cannot resolve it
    // Clip to the frame: beyond t_end the ray has left the screen (a miss).
    float t_end = 1.0;
    for (int a = 0; a < 2; ++a) {
        if (g_ds[a] > 0.0)
            t_end = min(t_end, (u_size[a] - g_s0[a]) / g_ds[a]);
        else if (g_ds[a] < 0.0)
            t_end = min(t_end, -g_s0[a] / g_ds[a]);
    }
    t_end = max(t_end - 1e-4 / px_len, 0.0);
    float t_start = 1.0 / px_len;                   // one pixel away from the start
    bool found = false;
#ifdef DEBUG
    g_debug = vec4(0.0);
#endif

#if TRACE_HIZ
    int max_level = u_hiz_levels - 1;
    float hiz_stride_t = (hiz_stride_px - 1.0) / px_len;
    g_plane_px = max(u_plane_px, hiz_stride_px);
    int level = 0;
    float t = t_start;
    float eps_t = 0.005 / max(abs(g_ds.x), abs(g_ds.y));
    // The walk stops at each candidate pixel and classify() runs outside it: the rays of a SIMD
    // group wait for each other at the candidate instead of running classify() on every step.
    vec2 exit_side = vec2(greaterThan(g_ds, vec2(0.0)));
    vec2 inv_ds = vec2(g_ds.x != 0.0 ? 1.0 / g_ds.x : 0.0, g_ds.y != 0.0 ? 1.0 / g_ds.y : 0.0);
    vec2 no_axis = vec2(g_ds.x != 0.0 ? 0.0 : 1e30, g_ds.y != 0.0 ? 0.0 : 1e30);  // never exits along it
    float inv_dk = g_dk != 0.0 ? 1.0 / g_dk : 0.0;
    // Three nested loops, each a do-while (llvmpipe runs a loop's body once more, under an empty lane mask, when
    // its lanes leave through the loop's condition) and each as small as it can be (llvmpipe runs every line of a
    // loop's body for all of its SIMD group's lanes, whichever path they take): the Hi-Z steps to the next
    // level-0 cell the min-max test does not pass; that cell's tangent-plane test (in_front(), the cheap pass
    // of classify(): about 2 per ray against about 22 steps); classify() at a candidate. The iteration count i
    // and every step are those of the walk as one loop (docs/llvmpipe.md).
    int i = 0;
    do {
        if (!(i < u_steps && t < t_end))
            break;
        bool candidate = false;
        ivec2 c = ivec2(0);
        float t_cross = t, t_exit = t, t_out = t;  // the candidate's [t_cross, t_out] in pixel c
        do {  // (entered where the walk goes on: the outer loop's test, or this loop's, has just passed)
            bool at_level0 = false;
            do {
#ifdef DEBUG
                g_iterations += 1.0;
#endif
                vec2 s = ray_screen(t);
                ivec2 cell = ivec2(floor(s)) >> level;
                vec2 zrange = texelFetch(u_hiz, cell, level).rg;
                float size = float(1 << level);
                vec2 t_axis = exit_axes(vec2(cell), size, exit_side, inv_ds, no_axis);
                t_exit = max(min(min(t_axis.x, t_axis.y), t_end), t);
                // in 1/depth (k, linear in t): in front of a depth z <=> k z > 1 (no reciprocal per step)
                float k_here = g_k0 + t * g_dk, k_exit = g_k0 + t_exit * g_dk;
                if (min(k_here, k_exit) * zrange.x > 1.0   // in front of everything in the cell
                        || max(k_here, k_exit) * zrange.y < 1.0) {  // or behind it all (backs, thickness)
                    t = t_exit + eps_t;
                    // Up as many levels as the cell's exit is a boundary of (at most HIZ_UP_LEVELS): leaving
                    // the last of its parent's cells along the ray the walk goes on at the parent's level (the
                    // grandparent's, leaving that too); inside the parent, at this level with the next cell.
#if HIZ_ALIGNED_CLIMB
                    int b = t_axis.x <= t_axis.y ? cell.x + int(exit_side.x) : cell.y + int(exit_side.y);
                    level = min(level + (b == 0 ? HIZ_UP_LEVELS : min(findLSB(b), HIZ_UP_LEVELS)), max_level);
#else
                    level = min(level + min(1, HIZ_UP_LEVELS), max_level);  // one level up after every passed cell
#endif
                    continue;
                }
                t_cross = t;
                if (k_here * zrange.x > 1.0 && g_dk != 0.0)  // advance to the crossing of the nearest depth
                    t_cross = clamp((1.0 / zrange.x - g_k0) * inv_dk, t, t_exit);
                if (level > 0) {
                    t = t_cross;
                    level -= 1;
                    continue;
                }
                at_level0 = true;
                break;
            } while (++i < u_steps && t < t_end);
            if (!at_level0)
                break;                              // the walk ended: no candidate
            c = clamp(ivec2(floor(ray_screen(t_cross))), ivec2(0), ivec2(u_size) - 1);
            // the ray's exit from c, in closed form as the cell's above (c is the cell, or where t_cross
            // reached the cell's far side, the next pixel)
            vec2 c_axis = exit_axes(vec2(c), 1.0, exit_side, inv_ds, no_axis);
            t_out = clamp(min(c_axis.x, c_axis.y), t_cross, t_end);
            ++i;                                    // (the step that reached c)
            if (!in_front(c, t_cross, t_out)) {
                candidate = true;
                break;
            }
            t = max(t_exit + eps_t, t_cross + hiz_stride_t);  // the cheap pass of classify(), here
        } while (i < u_steps && t < t_end);
        if (!candidate)
            break;
        int verdict = classify(c, t_cross, t_out);
#ifdef DEBUG
        g_classify += 1.0;
#endif
        if (verdict != PASS) {
            found = verdict == ACCEPT;
            break;
        }
        // passed or behind: walk on past the cell, at level 0 by at least the ray's stride
        t = max(t_exit + eps_t, t_cross + hiz_stride_t);
    } while (i < u_steps && t < t_end);
#else
    g_plane_px = u_plane_px;
    float stride = max(stride_px, (t_end - t_start) * px_len / float(u_steps));
    float eps_t = 0.005 / max(abs(g_ds.x), abs(g_ds.y));
    float dt = stride / px_len;
    float t_prev = t_start;
    bool prev_front = true;
    for (int i = 0; i < u_steps && t_prev < t_end; ++i) {
#ifdef DEBUG
        g_iterations += 1.0;
#endif
        float t = min(t_prev + dt, t_end);
        ivec2 c = ray_pixel(t);
        bool front = ray_depth(t) < scene_depth(c);
        if (!front) {
            float th = t_prev;                      // behind since the last sample: test from there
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
            // test the pixels from the candidate to the sample, one by one
            int verdict = PASS;
            float tc = th;
            for (int j = 0; j < 32 && tc <= t; ++j) {
                ivec2 ch = ray_pixel(tc);
                float t_out = clamp(cell_range(vec2(ch), 1.0).y, tc, t_end);
                verdict = classify(ch, tc, t_out);
#ifdef DEBUG
                g_classify += 1.0;
#endif
                if (verdict != PASS)
                    break;
                tc = t_out + eps_t;
            }
            if (verdict != PASS) {
                found = verdict == ACCEPT;
                break;
            }
        }
        prev_front = front;
        t_prev = t;
    }
#endif

    if (!found)
        return false;
    hit_point = g_hit_point;
    hit_distance = length(hit_point - p);
    hit_screen = screen_of(hit_point);
    return true;
}

float confidence(vec2 s, float distance, float edge_fade)
{
    vec2 edge = min(s, u_size - s) / (edge_fade * u_size);
    float a = clamp(min(edge.x, edge.y), 0.0, 1.0);
    return a * (1.0 - smoothstep(0.9, 1.0, distance / u_max_distance));
}



// The hit's radiance toward the ray's origin (docs/ssr.md, "The hit's radiance toward the ray"). lit at
// the hit (`colour`, bilinear at screen point s) is its radiance toward the camera. Its environment terms
// are re-shaded for v = -d, d the ray's world direction, with the lighting pass's formulas
// (environment.frag): the specular (the split sum: prefiltered cube along the lobe's axis times F0 A + B
// at n.v; env_specular, bilinear as colour, is what lit holds of it) replaced, the multiple-scattering and
// diffuse terms changed by their n.v weights. The normal is the hit's own (g_hit_normal: on a curved pixel
// the osculating sphere's at the hit point, not the pixel centre's), the material that of the pixel whose
// surface classify() accepted (g_hit_pixel). With LIGHTS > 0 the lights' terms (direct.frag) are re-shaded
// too: lit's (u_direct, the lighting's own sum of them, bilinear as colour) replaced by lights_toward().
#if LIGHTS > 0
// The lights' terms at the hit (point p, normal n, the pixel c's material) toward v: per light that reaches p
// (light_incident(): the range window), its BRDF x n.l toward v (direct.frag's cook_torrance_cos: single
// scattering, multiple scattering and diffuse, all of which change with n.v; a the albedos at n.v from the
// lighting's LUT) times its irradiance and its visibility at c (the shadow pass's, which lit holds). Lights
// never carry the material's occlusion.
vec3 lights_toward(ivec2 c, vec3 p, vec3 n, vec3 v, vec3 base_color, float metallic, float roughness, Albedos a,
                   float spread)
{
    // the lobe widened by the spread of half vectors the ray stands for (toward_ray()): alpha^2 + spread^2
    float alpha = ggx_alpha(roughness);
    float lobe_roughness = min(sqrt(sqrt(alpha * alpha + spread * spread)), 1.0);
    vec3 sum = vec3(0.0);
    for (int i = 0; i < LIGHTS; ++i) {  // a constant bound: unrolled, each sampler indexed by a constant
        if (i >= u_light_count)
            break;
        vec3 l;
        bool reached;
        vec3 incident = light_incident(u_lights[i], u_light_radiance[i], u_spot_direction[i], u_spot_cone[i],
                                       u_light_range[i], p, l, reached);
        float n_dot_l = dot(n, l);
        if (!reached || n_dot_l <= 0.0 || max(incident.r, max(incident.g, incident.b)) <= 0.0)
            continue;  // beyond the range, behind the surface, outside a spot's cone: nothing to fetch
        float visibility = texelFetch(u_light_visibility[i], c, 0).r;
        vec2 ab_l = brdf_lut_lookup(u_brdf_lut, n_dot_l, roughness);
        sum += cook_torrance_cos(n, v, l, base_color, metallic, lobe_roughness, a, ab_l) * incident * visibility;
    }
    return sum;
}
#endif

vec3 toward_ray(vec3 colour, vec2 s, vec3 d, float cone, float distance)
{
    ivec2 c = g_hit_pixel;
    vec3 n = g_hit_normal;
    vec3 material = texelFetch(u_material, c, 0).rgb;  // metallic, roughness, occlusion
    vec3 base_color = texelFetch(u_albedo, c, 0).rgb;
    float roughness = material.g;
    vec3 v = -d;
    vec3 v_camera = normalize(u_eye - g_hit_point);
    float n_dot_v = max(dot(n, v), MIN_N_DOT_V);
    float n_dot_c = max(dot(n, v_camera), MIN_N_DOT_V);
    bool env = u_has_environment != 0;
    vec2 ab = env ? brdf_lut_lookup(u_brdf_lut, n_dot_v, roughness) : brdf_approx(n_dot_v, roughness);
    vec2 ab_c = env ? brdf_lut_lookup(u_brdf_lut, n_dot_c, roughness) : brdf_approx(n_dot_c, roughness);
    vec2 moments = brdf_moments_lookup(u_brdf_moments, roughness);
    Albedos a = brdf_albedos(base_color, material.r, ab, moments);
    Albedos a_c = brdf_albedos(base_color, material.r, ab_c, moments);
    vec3 prefiltered = u_ambient, irradiance = u_ambient;
    if (env) {
        vec3 r = reflect(-v, n);
        if (u_dominant_direction != 0)
            r = specular_dominant_direction(n, r, roughness);
        prefiltered = u_environment_intensity
                    * textureLod(u_specular, r, specular_lod(roughness, u_specular_levels,
                                                       float(textureSize(u_specular, 0).x))).rgb;
        irradiance = u_environment_intensity * texture(u_irradiance, n).rgb;
    }
    vec3 toward_camera = textureLod(u_env_specular, s / u_size, 0.0).rgb;  // bilinear, as colour
    // the multiple-scattering and diffuse terms' change with n.v (their (1 - E) and (1 - e_d) weights; the
    // diffuse cubes' kernel taken as the irradiance cube's); without an environment (a uniform radiance; the
    // lighting's own LUT and moments are not at hand) they stay as seen from the camera
    vec3 change = env ? (a.f_ms * (a_c.e_v - a.e_v) + (1.0 - material.r) * (a_c.e_d - a.e_d) * base_color) * irradiance
                      : vec3(0.0);
    change *= material.b;
    vec3 lights = vec3(0.0);
#if LIGHTS > 0
    // the lights' terms: lit's own toward the camera taken out (direct, bilinear as colour: what the bilinear
    // colour holds of them, however sharp a highlight), theirs at the hit toward the ray put back; their albedos
    // come from the lighting's LUT, the environment's (a above) or without one the lighting pass's own (bound to
    // u_brdf_lut and u_brdf_moments then), not the analytic fit
    Albedos la = a;
    if (!env)
        la = direct_albedos(u_brdf_lut, u_brdf_moments, n, v, base_color, material.r, roughness);
    change -= textureLod(u_direct, s / u_size, 0.0).rgb;
    // The ray stands for a cone of directions `cone` radians wide (its share of the receiver's lobe): across it
    // the view direction at the hit turns by cone (its half vectors by half that) and the hit point moves by
    // distance * cone over a surface whose normal turns by its curvature per metre. A light's highlight is
    // averaged over those half vectors (the lobe widened by their spread), as the environment along a lobe ray
    // is the cube prefiltered over its share: a highlight sharper than the cone is not one ray's alone.
    float spread = 0.5 * cone + distance * cone * g_hit_curvature;
    lights = lights_toward(c, g_hit_point, n, v, base_color, material.r, roughness, la, spread);
#endif
    return max(colour - toward_camera + change, vec3(0.0)) + lights + material.b * prefiltered * a.fss_ess;
}

#if HALF
// The pixel of texel t's 2 x 2 block whose lobe ray t traces: the first of the block's pixels, in an
// order that starts at another corner on each texel of a 2 x 2 of texels (so every 4 x 4 block of
// pixels has one ray from each corner), whose class is CLASS_HALF. False where none is (the class
// test of the pass only shades texels where one is).
bool half_pixel(ivec2 t, out ivec2 pixel, out vec4 position, out float roughness)
{
    for (int k = 0; k < 4; ++k) {
        pixel = half_block_pixel(t, k);
        if (any(greaterThanEqual(pixel, ivec2(u_size))))
            continue;
        if (is_class(texelFetch(u_classes, pixel, 0).r, CLASS_HALF)) {
            position = texelFetch(u_position, pixel, 0);
            roughness = texelFetch(u_material, pixel, 0).g;
            return true;
        }
    }
    return false;
}
#endif

#if HALF
void trace_texel(ivec2 cell)
{
    // cell: the texel, its point of the sample set
    out_key = uvec4(0u);
    out_sample_ray = vec4(0.0);
    out_sample_value = vec4(0.0);
    out_hits = 0.0;
    ivec2 pixel;
    vec4 position;
    float roughness;
    if (!half_pixel(cell, pixel, position, roughness))
        return;
#else
void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    ivec2 cell = pixel;
    out_ssr = vec4(0.0);
    out_hit = vec4(0.0);
    out_ray = 0.0;
#if LOBE
    out_sample_ray = vec4(0.0);
    out_sample_value = vec4(0.0);
#endif
    vec4 position = texelFetch(u_position, pixel, 0);
    float roughness = texelFetch(u_material, pixel, 0).g;
    if (position.a < 0.5)
        return;
    if (roughness >= u_cutoff)
        return;
#endif
    vec3 n = normalize(texelFetch(u_normal, pixel, 0).xyz);
    vec3 v = normalize(u_eye - position.xyz);
    vec3 r = reflect(-v, n);
    vec3 p0 = (u_view * vec4(position.xyz, 1.0)).xyz;
    float stride_px = 1.0 + 3.0 * roughness / u_cutoff;
    g_start_pixel = pixel;
    g_start_p = position.xyz;
    g_start_n = n;
    g_start_depth = -p0.z;

    vec3 hit_point;
    vec2 s;
    float distance;
    // the Hi-Z walk's level-0 stride grows with roughness
    float hiz_stride_px = 1.0 + u_hiz_stride_per_roughness * roughness;
#if HALF
    out_key = uvec4(floatBitsToUint(position.xyz), packSnorm2x16(oct_encode(n)));
#endif
    // The mirror ray, or on a glossy pixel its lobe rays: one (u_pixel_rays in the multi pass, whose first
    // is the one a glossy pixel sends; the others only its own resolve counts).
#if MULTI
    int pixel_rays = roughness >= u_wide_roughness ? u_wide_rays : u_pixel_rays;
    out_multi_sum = vec4(0.0);
    out_multi_weight = 0.0;
    int multi_hits = 0;             // the pixel's rays so far that hit and weigh (enter the sum)
#else
    const int pixel_rays = 1;
#endif
#if LOBE
    // the lobe's axis: the one the composite's cube is looked up along
    vec3 axis = u_dominant_direction != 0 ? specular_dominant_direction(n, r, roughness) : r;
#endif
    int k = 0;
    do {
        vec3 dir = r;
        float edge_fade = u_edge_fade;
        bool traced = true;
#if LOBE
        bool glossy = roughness >= u_lobe_roughness;
        float density = 0.0;
        vec4 sample_ray = vec4(0.0), sample_value = vec4(0.0);
        if (glossy) {
            // One GGX lobe ray instead of the mirror ray, from the split sum's lobe (h ~ D(h) (axis.h),
            // N = V = axis, restricted to L.axis > 0; the axis the composite's cube is looked up along),
            // its sample the cell's point of its 4 x 4 block's set (pixel_sample; the cell is the pixel,
            // or in the half-resolution pass its texel; pixel_sample_k for the multi pass's k-th ray); the
            // composite's resolve reuses the block's rays. Under the surface the split sum's cube stands:
            // not traced.
            float alpha = max(roughness * roughness, 1e-4);
            float a2 = alpha * alpha;
            vec3 up = abs(axis.z) < 0.999 ? vec3(0.0, 0.0, 1.0) : vec3(1.0, 0.0, 0.0);
            vec3 tx = normalize(cross(up, axis));
            vec3 ty = cross(axis, tx);
#if MULTI
            vec2 xi = fract(pixel_sample_k(cell, k) + u_sample_shift);
#else
            vec2 xi = fract(pixel_sample(cell) + u_sample_shift);
#endif
            float u = xi.x / (1.0 + a2);
            float cos2 = (1.0 - u) / (1.0 + (a2 - 1.0) * u);
            float hz = sqrt(cos2), sin_t = sqrt(max(0.0, 1.0 - cos2));
            float phi = 6.283185307179586 * xi.y;
            vec3 h = sin_t * cos(phi) * tx + sin_t * sin(phi) * ty + hz * axis;
            dir = normalize(2.0 * hz * h - axis);      // reflect(-axis, h)
            // the ray's density in L (up to the 1/4 all densities share, shaders/ssr/lobe.glsl)
            density = d_ggx(axis, h, hz, alpha) * (1.0 + a2);
            sample_ray = vec4(dir, -density);          // a miss: the direction, density negated
            edge_fade = u_lobe_edge_fade;
            traced = dot(dir, n) > 0.0;
        }
#endif
        if (traced && trace(position.xyz, p0, dir, stride_px, hiz_stride_px, hit_point, s, distance)) {
            float a = confidence(s, distance, edge_fade);
            if (a > 0.0) {
                vec3 colour = textureLod(u_lit, s / u_size, 0.0).rgb;  // bilinear (u_lit's sampler)
#if TOWARD_RAY
#if LIGHTS > 0
                // the share of the receiver's lobe the ray stands for: one of RESOLVE_SAMPLES, its directions
                // about alpha / 2 wide (u_light_cone 0.5; the mirror ray: of the receiver's near-mirror lobe too)
                float cone = u_light_cone * ggx_alpha(roughness);
#else
                float cone = 0.0;
#endif
                colour = toward_ray(colour, s, dir, cone, distance);
#endif
#if !HALF
                if (k == 0) {
                    out_ssr = vec4(colour, a);
                    out_hit = vec4(hit_point, a);
                    out_ray = distance;
                }
#endif
#if LOBE
                if (glossy) {
                    // what the hit replaces: the environment along the ray, prefiltered over the share
                    // of the lobe one of the resolve's RESOLVE_SAMPLES rays stands for (a lobe that many
                    // times narrower: width ~ alpha, perceptual roughness r N^(-1/4))
                    vec3 env = u_has_environment != 0
                        ? u_environment_intensity * textureLod(u_specular, dir, specular_lod(
                              roughness * pow(float(RESOLVE_SAMPLES), -0.25), u_specular_levels,
                              float(textureSize(u_specular, 0).x))).rgb
                        : u_ambient;
                    sample_ray = vec4(hit_point, density);
                    sample_value = vec4(a * (colour - env), a);
#if HALF
                    out_hits = 1.0;
#endif
                }
#endif
            }
        }
#if LOBE
        if (k == 0) {
            out_sample_ray = sample_ray;
            out_sample_value = sample_value;
        }
#endif
#if MULTI
        {   // the resolve's sums over the pixel's own rays (composite.frag's resolve_multi adds the block's)
            bool hit;
            float w = tap_weight(position.xyz, n, axis, roughness * roughness, sample_ray, hit);
            out_multi_weight += w;
            if (hit)
                out_multi_sum += w * sample_value;
            if (hit && w > 0.0)
                multi_hits += 1;
        }
        // The stop after misses (multi.py, MISS_STOP): where none of the first u_miss_stop rays (a stratified
        // subset of the pixel's: pixel_sample_k) added a hit to the sum, the others are taken to miss too, at
        // the traced rays' mean weight (the weight scaled by rays / traced, so that the pixel's own rays keep
        // their share against the block's in resolve_multi; the sum holds no hit to scale).
        if (k + 1 == u_miss_stop && multi_hits == 0 && k + 1 < pixel_rays) {
            out_multi_weight *= float(pixel_rays) / float(k + 1);
            break;
        }
#endif
    } while (++k < pixel_rays);
#if defined(DEBUG) && !HALF
    out_hit = vec4(g_debug.x, g_classify, g_debug.z, g_iterations);
#endif
}

#if HALF
void main()
{
    ivec2 cell = half_texel_of_fragment(ivec2(gl_FragCoord.xy), u_half_tiles);
    trace_texel(cell);
    imageStore(u_key_image, cell, out_key);
    imageStore(u_ray_image, cell, out_sample_ray);
    imageStore(u_value_image, cell, out_sample_value);
    imageStore(u_hits_image, cell, vec4(out_hits));
}
#endif
