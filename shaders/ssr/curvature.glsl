// The normal curvature of a pixel's surface along a screen axis (docs/ssr.md, "Trace"; the trace's
// classify() asks for it at its candidates): the mean over the two neighbours e = p +- step that lie
// within two pixel footprints of p's tangent plane with normals within acos(same_normal_cos) of its own
// of dot(n_e - n, p_e - p) / |p_e - p|^2 (1/m, > 0 convex; 0 where neither shows the same surface).
// p's world point pw and unit normal n; position: RGBA32F world xyz, a covered; normal: world normals.
// `count`: how many of the two showed p's surface (0: the curvature is unknown along that axis, not 0).
float axis_curvature(sampler2D position, sampler2D normal, ivec2 size, ivec2 p, ivec2 step, vec3 pw, vec3 n,
                     float footprint, float same_normal_cos, out float count)
{
    float sum = 0.0;
    count = 0.0;
    for (int k = 0; k < 2; ++k) {
        ivec2 e = k == 0 ? p + step : p - step;
        if (any(lessThan(e, ivec2(0))) || any(greaterThanEqual(e, size)))
            continue;
        vec4 p_e = texelFetch(position, e, 0);
        vec3 d = p_e.xyz - pw;
        if (p_e.a < 0.5 || abs(dot(d, n)) > 2.0 * footprint)
            continue;
        vec3 n_e = normalize(texelFetch(normal, e, 0).xyz);
        if (dot(n_e, n) < same_normal_cos)
            continue;
        sum += dot(n_e - n, d) / max(dot(d, d), 1e-12);
        count += 1.0;
    }
    return count > 0.0 ? sum / count : 0.0;
}
