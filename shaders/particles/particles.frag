#version 450 core
// Light particles: a soft round sprite of linear radiance u_radiance x
// exp(-4 rho^2) (rho = distance from the sprite centre, 1 at its edge),
// added to the beauty (blending ONE, ONE).
uniform vec3 u_radiance;        // linear RGB

in float v_phase;
layout(location = 0) out vec4 out_color;

void main()
{
    vec2 c = gl_PointCoord * 2.0 - 1.0;
    float rho2 = dot(c, c);
    if (rho2 > 1.0)
        discard;
    float glow = exp(-4.0 * rho2) * (0.6 + 0.4 * v_phase);
    out_color = vec4(u_radiance * glow, 0.0);
}
