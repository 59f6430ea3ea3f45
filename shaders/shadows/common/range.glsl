// The per-pixel range test of the screen-space shadow steps (runtime/passes/shadows/base.py
// ShadowPass.range_uniforms): u_range_sphere xyz = the light's centre (world metres), w = its squared range
// grown by RANGE_TEST_SLACK (a point judged beyond it lies beyond the lighting pass's window too, whatever
// the two shaders' float rounding), 0 = no test (no range, or the test off).
uniform vec4 u_range_sphere;

bool beyond_range(vec3 p)
{
    vec3 r = p - u_range_sphere.xyz;
    return u_range_sphere.w > 0.0 && dot(r, r) > u_range_sphere.w;
}
