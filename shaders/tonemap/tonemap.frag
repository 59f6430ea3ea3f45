#version 450 core
// Linear HDR -> display: bloom mixed in (lerp, so the total light is kept), exposure,
// ACES filmic fit (Narkowicz 2015), then the sRGB transfer curve. The target is plain RGBA8
// holding the encoded values.
uniform sampler2D u_beauty;        // RGBA float linear radiance, pre-bloom
uniform sampler2D u_bloom;         // RGBA float linear radiance, the blurred image (same size)
uniform float u_bloom_strength;    // fraction of the light scattered into the blur
uniform float u_exposure;          // multiplier applied before the curve

layout(location = 0) out vec4 out_ldr;

vec3 aces_fitted(vec3 x)
{
    const float a = 2.51, b = 0.03, c = 2.43, d = 0.59, e = 0.14;
    return clamp((x * (a * x + b)) / (x * (c * x + d) + e), 0.0, 1.0);
}

vec3 linear_to_srgb(vec3 c)
{
    vec3 lo = c * 12.92;
    vec3 hi = 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055;
    return mix(lo, hi, step(vec3(0.0031308), c));
}

void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec3 beauty = texelFetch(u_beauty, pixel, 0).rgb;
    vec3 bloom = texelFetch(u_bloom, pixel, 0).rgb;
    vec3 hdr = mix(beauty, bloom, u_bloom_strength) * u_exposure;
    out_ldr = vec4(linear_to_srgb(aces_fitted(max(hdr, vec3(0.0)))), 1.0);
}
