// Irregular z-buffer of a directional light (IZB_ORTHO): the one orthographic grid.
//
// Light space: x = dot(p, u_axis_u), y = dot(p, u_axis_v) for a world point p (u_axis_u, u_axis_v
// and the light's direction orthonormal); depth along the direction is not used (casters are not
// clipped in depth). The grid spans the bounds [lo, hi] of the receivers' (x, y), padded by a
// small fraction, in LIGHT_RES x LIGHT_RES texels: texel coordinates (xy - origin) * scale.
// The bounds live in the ortho_bounds buffer as order-preserving uints (ordered_bits: a < b as
// floats <=> ordered_bits(a) < ordered_bits(b) as uints), so atomicMin / atomicMax reduce them
// (fit.comp) and the later stages read them without a trip to the CPU.
uniform vec3 u_axis_u;   // unit, perpendicular to the light's direction
uniform vec3 u_axis_v;   // unit, perpendicular to the direction and to u_axis_u

layout(std430, binding = 4) buffer ortho_bounds {
    uint bounds_lo[2];   // ordered_bits of min x, min y over the covered G-buffer points
    uint bounds_hi[2];   // ordered_bits of max x, max y
};

uint ordered_bits(float x)
{
    uint u = floatBitsToUint(x);
    return (u & 0x80000000u) != 0u ? ~u : (u | 0x80000000u);
}

float ordered_float(uint o)
{
    return uintBitsToFloat((o & 0x80000000u) != 0u ? (o & 0x7FFFFFFFu) : ~o);
}

vec2 light_xy(vec3 p)
{
    return vec2(dot(p, u_axis_u), dot(p, u_axis_v));
}

// The grid of the current bounds: texel coordinates = (light_xy(p) - origin) * scale. False when no
// receiver was covered (empty bounds): there is nothing to shadow.
bool ortho_grid(out vec2 origin, out vec2 scale)
{
    vec2 lo = vec2(ordered_float(bounds_lo[0]), ordered_float(bounds_lo[1]));
    vec2 hi = vec2(ordered_float(bounds_hi[0]), ordered_float(bounds_hi[1]));
    origin = vec2(0.0);
    scale = vec2(1.0);
    if (!(lo.x <= hi.x && lo.y <= hi.y))
        return false;
    // Padding: every receiver maps strictly inside the grid despite float rounding.
    vec2 pad = 1e-4 * (hi - lo) + 1e-5 * max(abs(lo), abs(hi)) + 1e-6;
    origin = lo - pad;
    scale = float(LIGHT_RES) / (hi - lo + 2.0 * pad);
    return true;
}
