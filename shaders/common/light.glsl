// One light for every pass: a homogeneous point u_light = (position, 1) for point, sphere and spot
// lights, (-direction, 0) for a directional light (the point at infinity the light comes from),
// as penumbra_core.records.Light.homogeneous() writes it. Every formula below holds for both w.

// Toward the light from p, not normalised: light - p for a light at a position (its length is the
// distance), the unit vector -direction for a directional light.
vec3 toward_light(vec4 light, vec3 p)
{
    return light.xyz - p * light.w;
}

// Away from the light through p (the way its rays travel there), not normalised.
vec3 from_light(vec4 light, vec3 p)
{
    return p * light.w - light.xyz;
}

// Distance from p to the light in metres; 0 for a directional light (its shadows have full strength).
float light_distance(vec4 light, vec3 p)
{
    return light.w == 0.0 ? 0.0 : distance(light.xyz, p);
}

// glTF's (KHR_lights_punctual) spot falloff: t^2 with t = clamp(cos * scale + offset, 0, 1), cos the
// cosine between the spot's direction and the light-to-point direction l_out (unit);
// scale = 1 / max(1e-3, cos inner - cos outer), offset = -cos outer * scale. (scale, offset) = (0, 1)
// for every light that is not a spot: no falloff.
float spot_falloff(vec3 spot_direction, vec2 scale_offset, vec3 l_out)
{
    float t = clamp(dot(spot_direction, l_out) * scale_offset.x + scale_offset.y, 0.0, 1.0);
    return t * t;
}
