#version 450 core
// Bloom upsample: a 3x3 tent (weights 1 2 1 / 2 4 2 / 1 2 1, / 16) of bilinear taps one source
// texel apart, scaled by u_scale; blended additively (ONE, ONE) onto the next larger level.
uniform sampler2D u_source;      // the smaller level, bilinear, clamp to edge
uniform vec2 u_target_size;      // pixels of the level written
uniform float u_scale;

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
    vec2 uv = gl_FragCoord.xy / u_target_size;
    vec2 t = 1.0 / vec2(textureSize(u_source, 0));
    vec3 sum = 4.0 * tap(uv);
    sum += 2.0 * (tap(uv + vec2(t.x, 0.0)) + tap(uv - vec2(t.x, 0.0))
                + tap(uv + vec2(0.0, t.y)) + tap(uv - vec2(0.0, t.y)));
    sum += tap(uv + t) + tap(uv - t)
         + tap(uv + vec2(t.x, -t.y)) + tap(uv + vec2(-t.x, t.y));
    out_color = vec4(sum * (u_scale / 16.0), 1.0);
}
