#version 450 core
// One direction of a separable Gaussian (one full-screen triangle per
// direction): out = sum_k w_k src(x + k u_direction) / sum_k w_k, k in
// [-u_radius, u_radius], w_k = exp(-k^2 / (2 sigma^2)); samples off the
// screen are clamped to the edge. 2 u_radius + 1 texture reads.
uniform sampler2D u_source;     // R32F
uniform ivec2 u_direction;      // (1, 0) or (0, 1)
uniform int u_radius;           // pixels
uniform float u_sigma;          // pixels

layout(location = 0) out float out_value;

void main()
{
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    ivec2 size = textureSize(u_source, 0);
    float sum = 0.0;
    float weight = 0.0;
    for (int k = -u_radius; k <= u_radius; ++k) {
        ivec2 q = clamp(pixel + k * u_direction, ivec2(0), size - 1);
        float w = exp(-float(k * k) / (2.0 * u_sigma * u_sigma));
        sum += w * texelFetch(u_source, q, 0).r;
        weight += w;
    }
    out_value = sum / weight;
}
