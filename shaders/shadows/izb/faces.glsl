// Irregular z-buffer: the layers of the light screen around a light at a position (needs
// common/cube.glsl). Face f has the basis (A, U, V): a direction r from the light lies on the face
// when ma = dot(r, A) > 0 and |dot(r, U)|, |dot(r, V)| <= ma; its texel position is
// (0.5 (dot(r, U), dot(r, V)) / ma + 0.5) LIGHT_RES.
// The cube (default): the 6 faces of common/cube.glsl. IZB_SPOT: one face, a perspective grid over
// a spot's cone: A = the spot's direction, U and V perpendicular unit vectors divided by
// tan(outer cone), so the face's pyramid is the square circumscribing the cone.
#ifdef IZB_SPOT
uniform vec3 u_spot_axes[3];   // A (unit), U / tan(outer), V / tan(outer)
vec3 face_a(int f) { return u_spot_axes[0]; }
vec3 face_u(int f) { return u_spot_axes[1]; }
vec3 face_v(int f) { return u_spot_axes[2]; }
// The face of direction r, -1 outside the spot's pyramid (no node: outside the cone, left lit).
int light_face(vec3 r)
{
    float ma = dot(r, u_spot_axes[0]);
    if (!(ma > 0.0) || abs(dot(r, u_spot_axes[1])) > ma || abs(dot(r, u_spot_axes[2])) > ma)
        return -1;
    return 0;
}
#else
vec3 face_a(int f) { return FACE_A[f]; }
vec3 face_u(int f) { return FACE_U[f]; }
vec3 face_v(int f) { return FACE_V[f]; }
int light_face(vec3 r) { return cube_face(r); }
#endif
