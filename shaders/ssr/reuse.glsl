// Reuse over frames (docs/ssr.md, "Reuse over frames"; runtime/passes/ssr/reuse.py): where a pixel that
// sends rays takes its previous result instead of tracing and resolving again. One function of the
// reprojection, shared by the Hi-Z level-0 pass (which decides), the copy passes and the composite (which
// take the history at the texel it gives), so that all agree to the bit.
#include "ssr/common.glsl"
uniform mat4 u_prev_view_proj;  // the history's camera: world -> clip

// Where the homogeneous world point x (w = 1 a point, w = 0 a direction: a point at infinity) is seen by the
// camera of world -> clip matrix view_proj (frame size `size`): s its window position (pixels), q the texel
// there; false where x is behind that camera or outside its frame.
bool project_point(mat4 view_proj, vec4 x, vec2 size, out ivec2 q, out vec2 s)
{
    vec4 clip = view_proj * x;
    q = ivec2(0);
    s = vec2(0.0);
    if (clip.w <= 0.0)
        return false;
    s = (clip.xy / clip.w * 0.5 + 0.5) * size;
    if (any(lessThan(s, vec2(0.0))) || any(greaterThanEqual(s, size)))
        return false;
    q = ivec2(floor(s));
    return true;
}

// ... in the previous frame (the history's camera)
bool reproject(vec4 x, vec2 size, out ivec2 q, out vec2 s)
{
    return project_point(u_prev_view_proj, x, size, q, s);
}

bool reproject(vec3 x, vec2 size, out ivec2 q, out vec2 s)
{
    return reproject(vec4(x, 1.0), size, q, s);
}

// The k-th (0-3) of the 4 texels that share an edge with texel t, clamped to the frame of `size` texels.
ivec2 edge_neighbour(ivec2 t, int k, ivec2 size)
{
    ivec2 o = t + ivec2(k == 0 ? -1 : k == 1 ? 1 : 0, k == 2 ? -1 : k == 3 ? 1 : 0);
    return clamp(o, ivec2(0), size - 1);
}

bool reproject(vec3 x, vec2 size, out ivec2 q)
{
    vec2 s;
    return reproject(x, size, q, s);
}

// The history texel whose result showed the reflection that the pixel at world point x, seen from `eye`, shows
// (docs/ssr-measurements.md "Under a moving camera"): with follow 0 where x's surface point reprojects to (a still
// camera, the half-resolution classes); else the reflection's virtual image x + d L (d = normalize(x - eye), L the ray
// length the history holds at the texel found so far, u_prev_ray_length; a miss, L = 0 there: the direction d,
// a point at infinity) reprojected, `follow` times from the surface point's texel. A planar mirror's virtual
// image stands still in the world, so its reprojection is the texel that showed the same reflected point.
// Every pass that reads the history of a reused pixel calls this one function (the level-0 pass that decides,
// the copy, the composite), so that all read the same texel.
uniform sampler2D u_prev_ray_length;  // R32F the history's `ray` target: hit distance (metres), 0 no hit
bool reuse_source(vec3 x, vec3 eye, int follow, vec2 size, out ivec2 q, out vec2 s)
{
    if (!reproject(x, size, q, s))
        return false;
    vec3 d = normalize(x - eye);
    for (int k = 0; k < follow; ++k) {
        float length_q = texelFetch(u_prev_ray_length, q, 0).r;
        if (!reproject(length_q > 0.0 ? vec4(x + d * length_q, 1.0) : vec4(d, 0.0), size, q, s))
            return false;
    }
    return true;
}

bool reuse_source(vec3 x, vec3 eye, int follow, vec2 size, out ivec2 q)
{
    vec2 s;
    return reuse_source(x, eye, follow, size, q, s);
}

// The follow with which the reused pixel p takes its history this frame (reuse_source's): u_reuse_follow where
// the level-0 pass found the followed result valid (bit 31 of the key it wrote for p, hiz_level0.frag), else 0.
uniform usampler2D u_reuse_keys;  // RGBA32UI this frame's keys (hiz_level0.frag's out_key)
uniform int u_reuse_follow;       // the followed passes' follow (0 with a still camera)
int reuse_follow(ivec2 p)
{
    return (texelFetch(u_reuse_keys, p, 0).w >> 31) != 0u ? u_reuse_follow : 0;
}

// The frame (mod the reuse period) on which the pixel c traces and resolves afresh: over tiles of
// 2^u_phase_shift pixels a side, the 2 x 2 Bayer index of the tile, plus 4 x that of the tile / 2 (for periods
// above 4), mod the period, so that with a period of 4 one tile of each 2 x 2 does each frame. Whole tiles,
// not single pixels: llvmpipe shades 4 x 4 blocks of pixels (a GPU 2 x 2 quads) together, and a lane whose
// pixel is reused still costs its group the whole shader. A pixel of class HALF (class index 3) takes its
// half-resolution texel's phase, over tiles of 2^u_half_phase_shift texels (reuse.py, half_phase_shift: the half
// trace's layout tiles, ssr/half_layout.glsl): the fragments of a sample-major tile walk rays of texels 4 apart
// (one point of the sample set), those of the other tiles 4 x 4 texels, and a whole tile fresh together keeps
// both kinds of SIMD group fresh or reused as a whole (a phase over 2 x 2 texels would leave every group of the
// texel layout a quarter fresh; over 4 x 4 texels, every group of the sample-major layout).
uniform int u_phase_shift;
uniform int u_half_phase_shift;
int reuse_phase(ivec2 pixel, uint index, int period)
{
    ivec2 c = index == 3u ? (pixel >> 1) >> u_half_phase_shift : pixel >> u_phase_shift;
    ivec2 b = c >> 1;
    int low = ((c.x ^ c.y) & 1) * 2 + (c.y & 1);
    int high = ((b.x ^ b.y) & 1) * 2 + (b.y & 1);
    return (low + 4 * high) % period;
}

// A pixel's key (hiz_level0.frag's out_key, read back by it and by reuse_classes.frag): world xyz as float
// bits, and w = class_index | age << 3 | the octahedral normal in 2 x 12 bits << 7 | followed << 31 (this
// frame's result taken where the reflection's virtual image reprojects to: reuse_follow). The class index:
uint key_class(uvec4 key)
{
    return key.w & 7u;
}

// ... its world point and unit normal
vec3 key_point(uvec4 key)
{
    return uintBitsToFloat(key.xyz);
}

vec3 key_normal(uvec4 key)
{
    return oct_decode(vec2(uvec2(key.w >> 7, key.w >> 19) & 4095u) / 2047.5 - 1.0);
}
