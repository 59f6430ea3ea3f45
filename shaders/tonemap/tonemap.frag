#version 450 core
// Linear HDR beauty -> display: exposure, ACES filmic fit (Narkowicz 2015),
// then the sRGB transfer curve. The target is plain RGBA8 holding the encoded values.
uniform sampler2D u_beauty;   // RGBA float linear radiance
uniform float u_exposure;     // multiplier applied before the curve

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
    vec3 hdr = texelFetch(u_beauty, ivec2(gl_FragCoord.xy), 0).rgb * u_exposure;
    out_ldr = vec4(linear_to_srgb(aces_fitted(hdr)), 1.0);
}
