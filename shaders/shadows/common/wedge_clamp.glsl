// Clamping a penumbra wedge (soft/wedge.geom, wedge/wedge.geom) to its caster's plane u_clamp (the plane the
// caster's volume ends at, runtime/culling.py clamp_planes; (0, 0, 0, 0): none). The wedge is the convex
// region of the edge e0 -> e1 and four rays (F0, B0 from e0, F1, B1 from e1); when both ends lie inside the
// plane and all four rays head out through it, cutting the wedge there leaves the same wedge inside the plane,
// closed by a far face on the plane whose corners are where the rays cross it. Any other wedge is extruded to
// infinity as before (each wedge is counted on its own, so the choice is per wedge).
uniform vec4 u_clamp;       // (n, d), unit n, inside n.x + d >= 0

const float CLAMP_HEADING = -1e-4;  // a ray must head out at least this steeply (cosine) to be cut

bool wedge_clamped(vec3 e0, vec3 e1, vec3 f0, vec3 b0, vec3 f1, vec3 b1)
{
    vec3 n = u_clamp.xyz;
    return dot(n, e0) + u_clamp.w > 0.0 && dot(n, e1) + u_clamp.w > 0.0 && dot(n, f0) < CLAMP_HEADING
        && dot(n, b0) < CLAMP_HEADING && dot(n, f1) < CLAMP_HEADING && dot(n, b1) < CLAMP_HEADING;
}

// Clip position of the far end of the ray from e along r (unit): where it crosses u_clamp when ``clamped``,
// else its point at infinity (w = 0).
vec4 wedge_far(mat4 view_proj, vec3 e, vec3 r, bool clamped)
{
    if (!clamped)
        return view_proj * vec4(r, 0.0);
    return view_proj * vec4(e + r * ((dot(u_clamp.xyz, e) + u_clamp.w) / -dot(u_clamp.xyz, r)), 1.0);
}
