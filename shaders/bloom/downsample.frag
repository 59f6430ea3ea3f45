#version 450 core
// One step of the bloom chain: the 13-tap downsample of Jimenez 2014 ("Next generation post
// processing in Call of Duty: Advanced Warfare"): five overlapping 4x4-texel boxes of
// bilinear taps, the centre box weighted 0.5 and the four corner boxes 0.125 each. The weights
// sum to 1, so each level keeps the mean radiance of the one above (no threshold, no Karis
// average: the chain is linear in the input).
uniform sampler2D u_source;      // linear radiance, bilinear, clamp to edge
uniform vec2 u_target_size;      // pixels of the level written (about half the source)

layout(location = 0) out vec4 out_color;

// Taps beyond the border read the image mirrored about its edge (a triangle wave in uv; with
// bilinear filtering and clamp to edge this equals GL's MIRRORED_REPEAT, which moderngl
// samplers do not offer). The mirrored extension keeps each level's mean exactly for even
// sizes, so no energy is lost or gained at the borders.
vec3 tap(vec2 uv)
{
    return texture(u_source, 1.0 - abs(1.0 - mod(uv, 2.0))).rgb;
}

void main()
{
    vec2 uv = gl_FragCoord.xy / u_target_size;  // this texel's centre, in source uv
    vec2 t = 1.0 / vec2(textureSize(u_source, 0));
    vec3 a = tap(uv + t * vec2(-2.0, 2.0));
    vec3 b = tap(uv + t * vec2(0.0, 2.0));
    vec3 c = tap(uv + t * vec2(2.0, 2.0));
    vec3 d = tap(uv + t * vec2(-1.0, 1.0));
    vec3 e = tap(uv + t * vec2(1.0, 1.0));
    vec3 f = tap(uv + t * vec2(-2.0, 0.0));
    vec3 g = tap(uv);
    vec3 h = tap(uv + t * vec2(2.0, 0.0));
    vec3 i = tap(uv + t * vec2(-1.0, -1.0));
    vec3 j = tap(uv + t * vec2(1.0, -1.0));
    vec3 k = tap(uv + t * vec2(-2.0, -2.0));
    vec3 l = tap(uv + t * vec2(0.0, -2.0));
    vec3 m = tap(uv + t * vec2(2.0, -2.0));
    vec3 result = 0.125 * (d + e + i + j)
                + 0.03125 * (a + c + k + m)
                + 0.0625 * (b + f + h + l)
                + 0.125 * g;
    out_color = vec4(result, 1.0);
}
