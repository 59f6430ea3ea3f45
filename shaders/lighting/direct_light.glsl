// One light's direct lighting at a surface point (docs/runtime.md, "The BRDF"), shared by the lighting pass
// (lighting/direct.frag) and the SSR trace's re-shade of a hit toward its ray (ssr/trace.frag, toward_ray()).
// Needs lighting/brdf.glsl, lighting/ibl.glsl and common/light.glsl included before it.
//
// The light (common/light.glsl): light the homogeneous point ((position, 1), or (-direction, 0) for a
// directional light), radiance = color * intensity (irradiance at 1 m at normal incidence; a directional
// light's anywhere), spot_direction (unit, the way a spot points), spot_cone (scale, offset) of spot_falloff
// ((0, 1) for lights without a cone), range metres (0 = unbounded, always for a directional light).

// The irradiance the light gives at p at normal incidence, before its visibility: radiance times the cone
// falloff of a spot, 1 / d^2 for a light at a position, and KHR_lights_punctual's range window
// clamp(1 - (d / range)^4, 0, 1)^2 when range > 0; l = the unit direction toward the light. reached = false
// where the range window is 0 (p at or beyond the range: the light adds nothing there).
vec3 light_incident(vec4 light, vec3 radiance, vec3 spot_direction, vec2 spot_cone, float range, vec3 p,
                    out vec3 l, out bool reached)
{
    vec3 to_light = toward_light(light, p);
    float d2 = max(dot(to_light, to_light), 1e-8);
    l = to_light * inversesqrt(d2);
    float attenuation = spot_falloff(spot_direction, spot_cone, -l) / (light.w == 0.0 ? 1.0 : d2);
    reached = true;
    if (range > 0.0) {
        float ratio2 = d2 / (range * range);
        float window = clamp(1.0 - ratio2 * ratio2, 0.0, 1.0);
        attenuation *= window * window;
        reached = window > 0.0;
    }
    return radiance * attenuation;
}

// The albedos the direct BRDF needs at n.v (n, v unit; v toward the viewer), from the split-sum LUT and its
// moments (the environment's, or the lighting pass's own without one).
Albedos direct_albedos(sampler2D lut, sampler2D moments, vec3 n, vec3 v, vec3 base_color, float metallic,
                       float roughness)
{
    float n_dot_v = max(dot(n, v), MIN_N_DOT_V);
    return brdf_albedos(base_color, metallic, brdf_lut_lookup(lut, n_dot_v, roughness),
                        brdf_moments_lookup(moments, roughness));
}
