#version 450 core
// Reflection composite (always in the frame; docs/ssr.md):
//   cube       = intensity * prefiltered(R, specular_lod(roughness))   (u_ambient without environment)
//   reflection = mix(cube, SSR colour at lod, SSR mask at lod)          (cube alone with SSR 0,
//                                                                        or roughness >= cutoff)
//   beauty     = lit - env_specular + occlusion (F0 A + B) reflection   (covered pixels)
//   beauty     = lit, reflection = 0                                    (background)
// reflection's alpha holds the SSR mask used (the AOV shows RGB only; tests read it).
// occlusion: the material's (G-buffer material.b), which multiplies every environment term of lit, and
// so the whole reflection that replaces env_specular (the cube fallback and SSR alike: an occluded
// texel is not brightened back). The lighting pass's env_specular is exactly occlusion (F0 A + B) * cube,
// so with SSR off beauty = lit to float rounding. With u_cube_from_env_specular = 1 (the lighting
// importance-samples the environment specular, which the composite does not repeat)
// cube = env_specular / (occlusion (F0 A + B)), the lighting's own estimate, where that weight is
// > 1e-6 (the prefiltered lookup elsewhere: there env_specular is 0 and so is what replaces it). The SSR lod follows the GGX cone footprint at the hit:
//   radius_px = u_lod_scale * 2 alpha L f_px / (|p - eye| + L),  lod = log2(max(radius_px, 1)),
// alpha = roughness^2, L the ray length (own hit, else the mask-weighted mean of the
// neighbourhood at lod 2), f_px the focal length in pixels; the virtual image of the hit lies
// |p - eye| + L from the eye.
#include "lighting/brdf.glsl"
#include "lighting/ibl.glsl"
#if SSR
#include "ssr/common.glsl"
#include "ssr/lobe.glsl"
#endif
// With SSR the composite is drawn once per pixel class (runtime/passes/ssr/classes.py), each program
// for its own class's pixels: PIXEL_CLASS 1 no ray (the cube), 2 the mirror ray (the mip chain),
// 3 a full-resolution lobe ray (resolve_glossy), 4 a half-resolution one (resolve_half), 5 several
// full-resolution lobe rays (resolve_multi), 6 a reused pixel of any class (reuse over frames: the history's
// reflection at the texel ssr/reuse.glsl's reuse_source() gives; runtime/passes/ssr/reuse.py).
#ifndef PIXEL_CLASS
#define PIXEL_CLASS 1
#endif
// PIXEL_CLASS 6 with REUSE_MOVING 0: the program of a still camera (FrameReuse.still), the history's texel where the
// point reprojects to and nothing else (llvmpipe would run the moving camera's reads under a lane mask all the same)
#ifndef REUSE_MOVING
#define REUSE_MOVING 1
#endif

uniform sampler2D u_lit;
uniform sampler2D u_env_specular;
uniform sampler2D u_position;
uniform sampler2D u_normal;
uniform sampler2D u_albedo;
uniform sampler2D u_material;
uniform samplerCube u_specular;
uniform sampler2D u_brdf_lut;
uniform int u_specular_levels;
uniform int u_has_environment;
uniform int u_dominant_direction;  // 1: the cube is looked up along the dominant direction
uniform int u_cube_from_env_specular;  // 1: cube = env_specular / (F0 A + B) (importance-sampled lighting)
uniform float u_environment_intensity;
uniform vec3 u_ambient;
uniform vec3 u_eye;
#if SSR
uniform sampler2D u_ssr;        // RGBA32F (colour, confidence) of the trace
uniform sampler2D u_ray;        // R32F hit distance
uniform sampler2D u_colour_chain;  // mips, see mips_reduce.comp
uniform sampler2D u_aux_chain;
uniform float u_chain_max_lod;
uniform float u_cutoff;
uniform float u_cutoff_fade;      // fraction of the cutoff over which SSR fades out below it
uniform float u_focal_px;
uniform float u_lod_scale;
uniform vec2 u_size;
uniform sampler2D u_sample_ray;   // RGBA32F per glossy pixel: hit (world point, density) or miss (direction, -density)
uniform sampler2D u_sample_value; // RGBA32F (A (lit at the hit - environment along the ray), A)
uniform float u_same_normal_cos;  // a neighbour's ray is reused when its normal is at least this close
uniform usampler2D u_half_key;    // RGBA32UI per texel: the traced pixel (world xyz bits, packSnorm2x16(oct normal))
uniform sampler2D u_half_ray;     // RGBA32F as u_sample_ray, the texel's ray
uniform sampler2D u_half_value;   // RGBA32F as u_sample_value
uniform sampler2D u_half_hits;    // R16F 1 where the texel's ray hit, mips 0-2 (box-averaged): > 0 where any did
#if PIXEL_CLASS == 6
#include "ssr/reuse.glsl"
uniform sampler2D u_prev_reflection;  // RGBA32F the previous frame's reflection (RGB, SSR mask)
uniform int u_reuse_bilinear;         // 1: read it bilinearly (the camera moved), 0: its texel
uniform usampler2D u_prev_keys;       // RGBA32UI the history's keys (ssr/reuse.glsl): its texels' points, normals
#endif
#if PIXEL_CLASS == 5
uniform sampler2D u_multi_sum;    // RGBA32F per pixel of the multi classes: sum over its rays of w (A (lit - env), A)
uniform sampler2D u_multi_weight; // R32F ... and of w
uniform float u_multi_neighbour_weight;  // the block's rays' weight against the pixel's own
#endif
#endif

layout(location = 0) out vec4 out_beauty;
layout(location = 1) out vec4 out_reflection;

#if SSR
// The glossy reflection's change from the cube, and its on-screen share, at a pixel (world point
// p, unit normal n, the lobe's axis r (the cube lookup's), alpha) from the rays of the 16 pixels
// (resolve_glossy) or half-resolution texels (resolve_half) around it, each reused from p
// (Stachowiak 2015): direction l from p to the ray's hit (its own direction on a miss), weight =
// reuse_weight() (lobe.glsl: p's lobe at l over the mixture of the ray's own density and p's at l; a
// ratio estimator, normalised by the weights' sum). A ray is reused when its origin shows p's surface
// (same_surface). What a hit changes: A (lit at the hit - the environment along it); a miss changes
// nothing. The lobe's part under p's horizon is the cube's (the split sum's; no ray leaves the surface
// into it): the taps whose direction lies under it are left out, and the rays above estimate the
// correction of the rest, its share 1 - lobe_below_horizon() (a tail sample under the horizon would
// otherwise stand for 1/16 of the lobe; strips/grazing at 0.13: 9.5 -> 5.9 %, docs/ssr.md).
// Both return (1 - below) (sum w A (lit - env), sum w A) / sum w, the sums over the taps above.

// (1 - the lobe's share under the horizon) (sum w A (lit - env), sum w A) / sum w: what the resolves return.
vec4 resolve_sums(vec4 sum, float weight, vec3 n, vec3 r, float alpha)
{
    return weight > 0.0 ? (1.0 - lobe_below_horizon(r, n, alpha)) * sum / weight : vec4(0.0);
}

// One pixel's footprint (metres) at world point p, as the same-surface tests take it: the distance from the eye
// over the focal length in pixels.
float pixel_footprint(vec3 p)
{
    return length(u_eye - p) / u_focal_px;
}

// Adds the rays of the 4 x 4 block of pixels around the pixel (offsets -2 .. 1: each of the 16 points of
// pixel_sample() once; the pixel's own unless `own`), each weight times `scale`, to sum and weight.
void add_block_rays(ivec2 pixel, vec3 p, vec3 n, vec3 r, float alpha, bool own, float scale, inout vec4 sum,
                    inout float weight)
{
    float footprint = pixel_footprint(p);
    int k = 0;
    do {
        ivec2 q = pixel + ivec2(k & 3, k >> 2) - 2;
        if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, ivec2(u_size))) || (!own && q == pixel))
            continue;
        vec4 ray = texelFetch(u_sample_ray, q, 0);
        if (ray.w == 0.0)
            continue;                           // no glossy ray there
        if (q != pixel && !same_surface(p, n, footprint, texelFetch(u_position, q, 0).xyz,
                                        normalize(texelFetch(u_normal, q, 0).xyz), u_same_normal_cos))
            continue;                           // another surface
        bool hit;
        float w = scale * tap_weight(p, n, r, alpha, ray, hit);
        weight += w;
        if (hit)
            sum += w * texelFetch(u_sample_value, q, 0);
    } while (++k < RESOLVE_SAMPLES);
}

// The rays of the 4 x 4 block of pixels around the pixel.
vec4 resolve_glossy(ivec2 pixel, vec3 p, vec3 n, vec3 r, float alpha)
{
    vec4 sum = vec4(0.0);
    float weight = 0.0;
    add_block_rays(pixel, p, n, r, alpha, true, 1.0, sum, weight);
    return resolve_sums(sum, weight, n, r, alpha);
}

#if PIXEL_CLASS == 5
// A pixel of the multi classes (its surface turns fast: the block's rays sample lobes turned away from its
// own): the sums over its own rays (u_multi_sum, u_multi_weight: the multi pass's, the first of those rays
// the one the block's pixels reuse) at full weight, the block's other rays at u_multi_neighbour_weight.
vec4 resolve_multi(ivec2 pixel, vec3 p, vec3 n, vec3 r, float alpha)
{
    vec4 sum = texelFetch(u_multi_sum, pixel, 0);
    float weight = texelFetch(u_multi_weight, pixel, 0).r;
    if (u_multi_neighbour_weight > 0.0)
        add_block_rays(pixel, p, n, r, alpha, false, u_multi_neighbour_weight, sum, weight);
    return resolve_sums(sum, weight, n, r, alpha);
}
#endif

// The rays of the 4 x 4 half-resolution texels around the pixel (each of the 16 points of
// pixel_sample() once): the window of texels nearest the pixel's centre (on each axis texels -2 .. 1
// from its own on an even pixel, -1 .. 2 on an odd one). Where none of them hit anything (u_half_hits
// at level 2, bilinear over the window: 0) the sum is 0 (the taps are not read). A hit's direction is
// the ray's own (from its origin, up to 4 px away: taken from p, a nearby hit would leave the narrow
// lobes of the rays it came from, and the hits would weigh less than the misses: the mask came out
// low, docs/ssr.md).
vec4 resolve_half(ivec2 pixel, vec3 p, vec3 n, vec3 r, float alpha)
{
    ivec2 size = textureSize(u_half_ray, 0);
    ivec2 lo = (pixel >> 1) - 2 + (pixel & 1);
    // the taps: a loop of a per-pixel count, 0 where no ray of the window hit anything (u_half_hits at
    // level 2, bilinear over the window), which llvmpipe leaves after one body where none of its lanes has a
    // tap (a 4 x 4 loop after an early return it unrolls and runs masked: 17 % slower, docs/ssr-measurements.md); a
    // do-while leaving through a break at its top, which costs no body more than the count (docs/llvmpipe.md)
    int taps = textureLod(u_half_hits, (vec2(lo) + 2.0) / vec2(textureSize(u_half_hits, 0)), 2.0).r > 0.0 ? 16 : 0;
    float footprint = pixel_footprint(p);
    vec4 sum = vec4(0.0);
    float weight = 0.0;
    int k = 0;
    do {
        if (k >= taps)
            break;
        ivec2 t = lo + ivec2(k & 3, k >> 2);
        if (any(lessThan(t, ivec2(0))) || any(greaterThanEqual(t, size)))
            continue;
        vec4 ray = texelFetch(u_half_ray, t, 0);
        if (ray.w == 0.0)
            continue;                           // no ray there
        uvec4 key = texelFetch(u_half_key, t, 0);
        vec3 origin = uintBitsToFloat(key.xyz);
        if (!same_surface(p, n, footprint, origin, oct_decode(unpackSnorm2x16(key.w)), u_same_normal_cos))
            continue;                           // another surface
        bool hit;
        float w = tap_weight(origin, n, r, alpha, ray, hit);
        weight += w;
        if (hit)
            sum += w * texelFetch(u_half_value, t, 0);
    } while (++k < taps);
    return resolve_sums(sum, weight, n, r, alpha);
}
#endif

void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 lit = texelFetch(u_lit, pixel, 0);
    vec4 position = texelFetch(u_position, pixel, 0);
    if (position.a < 0.5) {
        out_beauty = lit;
        out_reflection = vec4(0.0);
        return;
    }
    vec3 n = normalize(texelFetch(u_normal, pixel, 0).xyz);
    vec3 base_color = texelFetch(u_albedo, pixel, 0).rgb;
    vec3 material = texelFetch(u_material, pixel, 0).rgb;
    float metallic = material.r;
    float roughness = material.g;
    float occlusion = material.b;
    vec3 v = normalize(u_eye - position.xyz);
    float n_dot_v = max(dot(n, v), MIN_N_DOT_V);
    vec3 f0 = specular_f0(base_color, metallic);
    vec3 r = reflect(-v, n);
    if (u_dominant_direction != 0)  // the same lookup direction as the lighting pass's cube term
        r = specular_dominant_direction(n, r, roughness);
    vec3 cube;
    vec2 ab;
    if (u_has_environment != 0) {
        cube = u_environment_intensity * textureLod(u_specular, r, specular_lod(roughness, u_specular_levels,
                                                                 float(textureSize(u_specular, 0).x))).rgb;
        ab = brdf_lut_lookup(u_brdf_lut, n_dot_v, roughness);
    } else {
        cube = u_ambient;
        ab = brdf_approx(n_dot_v, roughness);
    }
    vec3 env_specular = texelFetch(u_env_specular, pixel, 0).rgb;
    vec3 e_spec = occlusion * (f0 * ab.x + ab.y);  // the weight of the reflection in beauty
    if (u_cube_from_env_specular != 0 && u_has_environment != 0)
        cube = mix(cube, env_specular / max(e_spec, vec3(1e-6)), greaterThan(e_spec, vec3(1e-6)));
    vec3 reflection = cube;
    float ssr_mask = 0.0;
#if SSR && PIXEL_CLASS == 6
    {
        ivec2 q;
        vec2 s;
#if REUSE_MOVING
        reuse_source(position.xyz, u_eye, reuse_follow(pixel), u_size, q, s);
#else
        reproject(position.xyz, u_size, q, s);
#endif
        // bilinear over the 2 x 2 texels around s where the camera moved, of those that showed the pixel's
        // surface (same_surface: a silhouette's texels of another surface weigh 0; none: the texel q), else the
        // texel (a still camera's point lands on its own texel's centre up to rounding, which a bilinear fetch
        // would pass on)
        vec4 previous = texelFetch(u_prev_reflection, q, 0);
#if REUSE_MOVING
        if (u_reuse_bilinear != 0) {
            vec2 f = s - 0.5;
            ivec2 base = ivec2(floor(f));
            f -= vec2(base);
            float footprint = pixel_footprint(position.xyz);
            vec4 sum = vec4(0.0);
            float weight = 0.0;
            for (int k = 0; k < 4; ++k) {
                ivec2 t = clamp(base + ivec2(k & 1, k >> 1), ivec2(0), ivec2(u_size) - 1);
                uvec4 key = texelFetch(u_prev_keys, t, 0);
                float w = ((k & 1) != 0 ? f.x : 1.0 - f.x) * ((k >> 1) != 0 ? f.y : 1.0 - f.y);
                if (w > 0.0 && same_surface(position.xyz, n, footprint, key_point(key), key_normal(key),
                                            u_same_normal_cos)) {
                    sum += w * texelFetch(u_prev_reflection, t, 0);
                    weight += w;
                }
            }
            if (weight > 0.0)
                previous = sum / weight;
        }
#endif
        reflection = previous.rgb;
        ssr_mask = previous.a;
    }
#elif SSR && PIXEL_CLASS != 1
    {
        float alpha = roughness * roughness;
        // SSR fades out over the last u_cutoff_fade of the roughness range below the cutoff, so
        // surfaces whose roughness straddles the cutoff (a roughness map) show no seam
        float weight = 1.0 - smoothstep((1.0 - u_cutoff_fade) * u_cutoff, u_cutoff, roughness);
#if PIXEL_CLASS != 2
        {
            // the glossy resolve: the split sum's cube plus what the rays of the 4 x 4 block that
            // hit something on screen change in it (control variate; no hit: the cube exactly)
#if PIXEL_CLASS == 4
            vec4 resolved = resolve_half(pixel, position.xyz, n, r, alpha);  // r: the cube's own axis
#elif PIXEL_CLASS == 5
            vec4 resolved = resolve_multi(pixel, position.xyz, n, r, alpha);
#else
            vec4 resolved = resolve_glossy(pixel, position.xyz, n, r, alpha);
#endif
            // A ray whose hit is darker than a sharp bright feature of the environment along it (what
            // is left of an extracted sun) gives a negative correction larger than the cube: no
            // radiance is negative, so the estimate is clamped there (it only ever moves toward the truth).
            reflection = max(cube + weight * resolved.rgb, vec3(0.0));
            ssr_mask = weight * resolved.a;
        }
#else
        {
            // the mirror ray, blurred by the mip chain over the cone footprint at the hit
            vec2 uv = (vec2(pixel) + 0.5) / u_size;
            float ray = texelFetch(u_ray, pixel, 0).r;
            if (texelFetch(u_ssr, pixel, 0).a <= 0.0) {
                vec4 aux2 = textureLod(u_aux_chain, uv, 2.0);
                ray = aux2.b > 1e-4 ? aux2.g / aux2.b : 0.0;
            }
            float radius = u_lod_scale * 2.0 * alpha * ray * u_focal_px / (length(u_eye - position.xyz) + ray);
            float lod = clamp(log2(max(radius, 1.0)), 0.0, u_chain_max_lod);
            vec4 c = textureLod(u_colour_chain, uv, lod);
#if PREMULTIPLIED
            vec4 aux = textureLod(u_aux_chain, uv, lod);
            vec3 colour = c.rgb / max(c.a, 1e-6);
            float mask = clamp(c.a / max(aux.r, 1e-6), 0.0, 1.0);
#else
            vec3 colour = c.rgb;
            float mask = clamp(c.a, 0.0, 1.0);
#endif
            mask *= weight;
            if (mask > 0.0)
                reflection = mix(cube, colour, mask);
            ssr_mask = mask;
        }
#endif
    }
#endif
    out_beauty = vec4(lit.rgb - env_specular + e_spec * reflection, lit.a);
    out_reflection = vec4(reflection, ssr_mask);  // alpha: the SSR mask used (not in the AOV)
}
