// Cube faces of the shadow map, stored as the 6 layers of a 2D array texture.
//
// Layer f = +X, -X, +Y, -Y, +Z, -Z, oriented as the faces of a GL cube map
// (OpenGL 4.5 core, table 8.19): for a direction r from the light, the face
// is its major axis (ties: X before Y before Z, + before -), and with that
// face's basis (A, U, V)
//     ma = dot(r, A) > 0,  sc = dot(r, U),  tc = dot(r, V),
//     s = 0.5 (sc / ma + 1),  t = 0.5 (tc / ma + 1)  in [0, 1],
// texel (column, row) = (floor(s R), floor(t R)) of that layer (row 0 first
// in memory). The distance pass renders face f with the 90-degree
// projection clip = (sc, tc, ma - 2 near, ma): window (x, y) = (s R, t R),
// so each texel holds the caster seen through its centre.

const vec3 FACE_A[6] = vec3[6](vec3( 1, 0, 0), vec3(-1, 0, 0), vec3(0,  1, 0),
                               vec3(0, -1, 0), vec3( 0, 0, 1), vec3(0,  0, -1));
const vec3 FACE_U[6] = vec3[6](vec3( 0, 0, -1), vec3( 0, 0, 1), vec3(1, 0, 0),
                               vec3( 1, 0,  0), vec3( 1, 0, 0), vec3(-1, 0, 0));
const vec3 FACE_V[6] = vec3[6](vec3( 0, -1, 0), vec3( 0, -1, 0), vec3(0, 0, 1),
                               vec3( 0,  0, -1), vec3( 0, -1, 0), vec3(0, -1, 0));

int cube_face(vec3 r)
{
    vec3 a = abs(r);
    if (a.x >= a.y && a.x >= a.z)
        return r.x >= 0.0 ? 0 : 1;
    if (a.y >= a.z)
        return r.y >= 0.0 ? 2 : 3;
    return r.z >= 0.0 ? 4 : 5;
}

// 90-degree perspective of face f; the far plane is at infinity
// (z_ndc = 1 - 2 near / ma), the near plane at ma = near.
vec4 cube_face_clip(int f, vec3 r, float near)
{
    float ma = dot(r, FACE_A[f]);
    return vec4(dot(r, FACE_U[f]), dot(r, FACE_V[f]), ma - 2.0 * near, ma);
}

// Texel (column, row, layer) of the cube seen in direction r (nearest, clamped to the face).
ivec3 cube_texel(vec3 r, float resolution)
{
    int f = cube_face(r);
    float ma = dot(r, FACE_A[f]);
    vec2 st = 0.5 * vec2(dot(r, FACE_U[f]), dot(r, FACE_V[f])) / ma + 0.5;
    int n = int(resolution);
    return ivec3(clamp(ivec2(floor(st * resolution)), ivec2(0), ivec2(n - 1)), f);
}
