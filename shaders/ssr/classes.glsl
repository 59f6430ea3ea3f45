// The SSR pixel classes (docs/ssr.md, "Pixel classes"; runtime/passes/ssr/classes.py): what a pixel
// needs, decided once per frame (hiz_level0.frag) and kept as the depth of the class buffer, against
// which each later pass draws its full-screen triangle at its class's depth, so that llvmpipe (and any
// GPU) shades only the pixels of that class (the early depth test drops the others before shading;
// a branch inside a full-screen pass would still cost every pixel the whole shader).
//   CLASS_NONE:   no ray (background, roughness >= cutoff): reflection = the cube;
//   CLASS_MIRROR: the mirror ray (roughness < lobe roughness), full resolution, read through the mips;
//   CLASS_GLOSSY: a lobe ray traced at full resolution, resolved from the 4 x 4 pixels around;
//   CLASS_HALF:   a lobe ray traced at half resolution (one pixel per 2 x 2 traces), resolved from
//                 the 4 x 4 half-resolution texels around: roughness >= half roughness, and a surface
//                 that turns by at most half_turn * alpha radians per pixel (the reused rays come
//                 from up to 4 px away: their lobes must be nearly the pixel's own);
//   CLASS_MULTI:  several lobe rays traced at full resolution (runtime/passes/ssr/multi.py), resolved
//                 mostly from its own: a glossy pixel whose surface turns by more than multi_turn * alpha
//                 radians per pixel against its quad neighbours that show the same surface (the 4 x 4
//                 block's rays then sample other lobes than its own);
//   CLASS_MULTI_FAST: more of them, where it turns by more than fast_turn * alpha, or where the lobe is
//                 narrower than lobe_px pixels (alpha < lobe_px * the angle of a pixel: the view direction
//                 turns by a pixel's angle per pixel, so the block's lobes are offset from the pixel's own by
//                 up to 2-3 pixel angles; the 0.13 strips at 256 x 144, docs/ssr.md).
// Codes are dyadic so that the window depth of a triangle at the code and the code written by
// gl_FragDepth reach the buffer's 24 bits the same way (depth test EQUAL). Read back (is_class) they
// are within 1e-7 of the code.
bool is_class(float depth, float code)
{
    return abs(depth - code) < 1e-3;
}

const float CLASS_NONE = 0.5;
const float CLASS_MIRROR = 0.125;
const float CLASS_GLOSSY = 0.25;
const float CLASS_HALF = 0.375;
const float CLASS_MULTI = 0.4375;
const float CLASS_MULTI_FAST = 0.46875;
// Reuse over frames (ssr/reuse.glsl): a pixel of a class that sends rays whose previous result is still
// valid, and which does not trace this frame, takes the class's reused code (reused_code; all above
// CLASS_NONE: no trace pass draws them; a triangle at CLASS_NONE with depth test LESS draws every reused
// pixel, one at CLASS_REUSED_HALF every reused pixel with full-resolution targets).
const float CLASS_REUSED_HALF = 0.5625;
const float CLASS_REUSED_MIRROR = 0.625;
const float CLASS_REUSED_GLOSSY = 0.75;
const float CLASS_REUSED_MULTI = 0.875;
const float CLASS_REUSED_MULTI_FAST = 0.9375;

// The class's index in the history keys (0 none, 1 mirror, 2 glossy, 3 half, 4 multi, 5 multi fast).
uint class_index(float code)
{
    return is_class(code, CLASS_MIRROR) ? 1u : is_class(code, CLASS_GLOSSY) ? 2u : is_class(code, CLASS_HALF) ? 3u
        : is_class(code, CLASS_MULTI) ? 4u : is_class(code, CLASS_MULTI_FAST) ? 5u : 0u;
}

// The code of the class of index `index` (0-5).
float class_code(uint index)
{
    return index == 1u ? CLASS_MIRROR : index == 2u ? CLASS_GLOSSY : index == 3u ? CLASS_HALF
        : index == 4u ? CLASS_MULTI : index == 5u ? CLASS_MULTI_FAST : CLASS_NONE;
}

// The reused code of the class of index `index` (1-5).
float reused_code(uint index)
{
    return index == 1u ? CLASS_REUSED_MIRROR : index == 2u ? CLASS_REUSED_GLOSSY : index == 3u ? CLASS_REUSED_HALF
        : index == 4u ? CLASS_REUSED_MULTI : CLASS_REUSED_MULTI_FAST;
}

// turn: how far the surface's normal turns per pixel (radians; NaN or large across a silhouette); same_turn:
// the same against the neighbours that show the same surface only (0 where none does); pixel_angle: one pixel's
// footprint at unit depth (radians).
float pixel_class(bool covered, float roughness, float turn, float cutoff, float lobe_roughness,
                  float half_roughness, float half_turn, float same_turn, float multi_turn, float fast_turn,
                  float pixel_angle, float lobe_px)
{
    if (!covered || roughness >= cutoff)
        return CLASS_NONE;
    if (roughness < lobe_roughness)
        return CLASS_MIRROR;
    bool half_res = roughness >= half_roughness && turn <= half_turn * roughness * roughness;
    if (half_res)
        return CLASS_HALF;
    float alpha = roughness * roughness;
    if (same_turn > fast_turn * alpha || alpha < lobe_px * pixel_angle)
        return CLASS_MULTI_FAST;
    return same_turn > multi_turn * alpha ? CLASS_MULTI : CLASS_GLOSSY;
}
