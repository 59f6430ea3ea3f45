#version 450 core
// Light particles: one point sprite per particle (world metres), sized so
// that it covers a sphere of u_size metres at its depth.
uniform mat4 u_view_proj;       // world -> clip
uniform float u_px_per_metre;   // pixels per metre at view depth 1 m
uniform float u_size;           // sprite diameter, metres
uniform float u_max_px;         // sprite size limit, pixels
uniform vec3 u_offset;          // metres the light has moved since the particles were placed

in vec3 in_position;
in float in_phase;              // [0, 1): per-particle brightness variation

out float v_phase;

void main()
{
    vec4 clip = u_view_proj * vec4(in_position + u_offset, 1.0);
    gl_Position = clip;
    gl_PointSize = clamp(u_size * u_px_per_metre / max(clip.w, 1e-4), 1.0, u_max_px);
    v_phase = in_phase;
}
