// Irregular z-buffer: a caster triangle on one light layer (needs faces.glsl; with IZB_ORTHO
// ortho.glsl instead): its light-screen projection and the conservative texel test.
#ifndef IZB_ORTHO
uniform float u_near;   // metres: triangle parts closer than this to the light's face plane are ignored
#endif

// Light-screen position (texels, face-local) of r = point - light on face f (ma > 0).
vec2 project(int f, vec3 r)
{
    float ma = dot(r, face_a(f));
    return (0.5 * vec2(dot(r, face_u(f)), dot(r, face_v(f))) / ma + 0.5) * float(LIGHT_RES);
}

// 2D edge functions (texels, >= 0 inside, either winding) of the light-screen triangle q; false
// when the triangle is edge-on (and then no texel of its box may be dropped).
bool edges_2d(vec2 q[3], out vec3 edge[3])
{
    edge = vec3[3](vec3(0.0), vec3(0.0), vec3(0.0));
    float area = (q[1].x - q[0].x) * (q[2].y - q[0].y) - (q[1].y - q[0].y) * (q[2].x - q[0].x);
    if (!(abs(area) > 1e-6))
        return false;
    float s = area > 0.0 ? 1.0 : -1.0;
    for (int k = 0; k < 3; ++k) {
        vec2 a = q[k], b = q[(k + 1) % 3];
        vec2 nn = s * vec2(-(b.y - a.y), b.x - a.x);   // E(x) = s cross(b - a, x - a)
        edge[k] = vec3(nn, -dot(nn, a));
    }
    return true;
}

// 2D edge functions of the triangle v (relative to the light) projected onto face f; false when
// they do not apply (a vertex before the near plane: the projection is not that triangle; or the
// triangle is edge-on), and then no texel of the box may be dropped.
bool triangle_edges(int f, vec3 v[3], float near, out vec3 edge[3])
{
    edge = vec3[3](vec3(0.0), vec3(0.0), vec3(0.0));
    for (int k = 0; k < 3; ++k)
        if (dot(v[k], face_a(f)) < near)
            return false;
    vec2 q[3] = vec2[3](project(f, v[0]), project(f, v[1]), project(f, v[2]));
    return edges_2d(q, edge);
}

#ifdef IZB_ORTHO
// The orthographic grid: texel position of the world point p (the grid of ortho_grid).
vec2 ortho_project(vec3 p, vec2 origin, vec2 scale)
{
    return (light_xy(p) - origin) * scale;
}
#endif

// The edge functions of the caster triangle v on layer f, as the rasterization stages see it:
// v relative to the light on a cube face, or (IZB_ORTHO) world points on the one grid (w = 1).
bool screen_edges(int f, vec3 v[3], out vec3 edge[3])
{
#ifdef IZB_ORTHO
    vec2 origin, scale;
    ortho_grid(origin, scale);
    vec2 q[3] = vec2[3](ortho_project(v[0], origin, scale), ortho_project(v[1], origin, scale),
                        ortho_project(v[2], origin, scale));
    return edges_2d(q, edge);
#else
    return triangle_edges(f, v, u_near, edge);
#endif
}

// Conservative: does the projected triangle touch the texel square of centre c? (The texel is
// inside the triangle's box already: with the box, the edge normals are the separating axes.)
bool touches(vec3 edge[3], vec2 c)
{
    for (int k = 0; k < 3; ++k)
        if (dot(edge[k].xy, c) + edge[k].z + (0.5 * (abs(edge[k].x) + abs(edge[k].y)) + 1e-2 * length(edge[k].xy)) < 0.0)
            return false;
    return true;
}
