"""The scene records the manifest, the pack and the runtime share: lights, views, materials.

One definition each: ``bake.manifest`` parses ``[[lights]]`` and ``[[views]]``
straight into :class:`Light` and :class:`View`, the bake writes them into the
pack's ``scene`` JSON record with :func:`dataclasses.asdict` (and
:meth:`Material.record`), and ``runtime.scene.load_scene`` reads them back with
``from_record``. Defaults here are the manifest's defaults
(docs/scene-format.md); everything is world space, metres, linear RGB.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

#: Every shadow method a light may name (manifest ``shadow``, ``--shadow LIGHT=METHOD``).
SHADOW_METHODS = ("volume", "soft", "wedge", "izb", "map", "pcss", "none")
#: Every light type: a point, a sphere of ``radius`` > 0 (an area light), a directional light (a sun:
#: parallel rays from a disc of ``angular_radius``), a spot (a point or sphere with a cone).
LIGHT_TYPES = ("point", "sphere", "directional", "spot")
#: The light types that sit at a position (all but ``directional``, which is at infinity).
POSITIONAL_LIGHT_TYPES = ("point", "sphere", "spot")
#: Largest ``angular_radius`` of a directional light, degrees.
MAX_ANGULAR_RADIUS = 10.0
#: The texture slots of a material, in the order the manifest documents them.
TEXTURE_SLOTS = ("base_color_map", "metallic_roughness_map", "normal_map")
#: A material's ``alpha_mode`` (glTF's ``alphaMode``): opaque, alpha-tested (cut out below
#: ``alpha_cutoff``) or blended (the runtime's approximation: docs/scene-format.md, "Alpha").
ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")
#: The cut-off a BLEND material's shadows are tested at (they are cut out, not blended: docs/hard-shadows.md).
BLEND_SHADOW_CUTOFF = 0.5
#: How a texture coordinate outside [0, 1] samples a map (glTF samplers' wrapS/wrapT, GL's wrap modes):
#: ``repeat`` the fractional part, ``mirrored_repeat`` every other repeat mirrored, ``clamp_to_edge``
#: the edge texels. A map without an entry in ``Material.wrap`` repeats on both axes.
WRAP_MODES = ("repeat", "mirrored_repeat", "clamp_to_edge")
#: The emission and occlusion maps (glTF ``emissiveTexture``, ``occlusionTexture``): texture slots too.
TEXTURE_SLOTS = TEXTURE_SLOTS + ("emissive_map", "occlusion_map")
#: The texture slots whose texels are sRGB-encoded colour (decoded to linear at upload); the others are linear data.
SRGB_TEXTURE_SLOTS = ("base_color_map", "emissive_map")
#: Material fields written into the pack's record only when they differ from their default, so that a
#: material without emission or occlusion keeps the record (and the bytes) it had before these fields.
OPTIONAL_MATERIAL_FIELDS = ("emissive", "emissive_strength", "occlusion_strength")


def _from_record(cls, record: dict, vectors: tuple[str, ...]):
    """``cls(**record)`` with the JSON arrays named in ``vectors`` turned back into tuples.

    An unknown key raises ``TypeError``, a vector that is not a sequence
    ``TypeError`` too: the pack loader reports either as a malformed record.
    """
    if not isinstance(record, dict):
        raise TypeError(f"{cls.__name__} record must be an object, not {type(record).__name__}")
    return cls(**{**record, **{key: tuple(record[key]) for key in vectors if key in record}})


@dataclass(frozen=True)
class Light:
    """A light. ``position`` (3,) world metres; ``color`` (3,) linear RGB ≥ 0.

    ``intensity``: for ``point``, ``sphere`` and ``spot`` a radiant intensity
    scale, the irradiance at distance d facing the light is ``color ·
    intensity / d²``; for ``directional`` the irradiance on a surface facing
    the light, ``color · intensity`` (W/m² in the scene's units).
    ``radius`` metres, > 0 for ``"sphere"``, ≥ 0 for ``"spot"`` (its area for
    the soft methods); ``shadow`` one of :data:`SHADOW_METHODS`;
    ``particles`` > 0 makes the demo draw the light as that many particles.

    ``direction`` (3,) the way the light travels (``directional``, ``spot``;
    unit length once baked: :meth:`normalized`); ``angular_radius`` degrees in
    [0, :data:`MAX_ANGULAR_RADIUS`], the half-angle of a directional light's
    disc (the sun is about 0.27, 0 a hard parallel light); ``inner_cone`` <
    ``outer_cone`` half-angles in degrees of a spot's cone, with glTF's smooth
    falloff between them (:func:`spot_falloff`). A directional light has no
    ``position`` (it is left at its default and never read).

    ``range`` metres, ≥ 0: 0 (the default) is an unbounded light; > 0 bounds a
    point, sphere or spot light (not a directional one, which ignores it) with
    KHR_lights_punctual's smooth window, the irradiance times
    :func:`range_window` (0 at and beyond ``range``); the runtime culls the
    casters and the screen beyond it.
    """

    name: str
    type: str = "point"
    position: tuple[float, float, float] = (0.0, 3.0, 0.0)
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 50.0
    radius: float = 0.0
    shadow: str = "volume"
    particles: int = 0
    direction: tuple[float, float, float] = (0.0, -1.0, 0.0)
    angular_radius: float = 0.0
    inner_cone: float = 0.0
    outer_cone: float = 45.0
    range: float = 0.0

    @property
    def is_directional(self) -> bool:
        return self.type == "directional"

    @property
    def is_spot(self) -> bool:
        return self.type == "spot"

    def normalized(self) -> Light:
        """This light with ``direction`` of unit length (the bake stores it so)."""
        length = sum(c * c for c in self.direction) ** 0.5
        if length == 0.0:
            raise ValueError(f"light {self.name!r}: direction must not be the zero vector")
        return replace(self, direction=tuple(float(c) / length for c in self.direction))

    def homogeneous(self) -> tuple[float, float, float, float]:
        """The light as a homogeneous point, the ``u_light`` (vec4) of the shaders: (position, 1) at a
        position, (−direction, 0) for a directional light (the point at infinity the light comes from)."""
        if self.is_directional:
            d = self.normalized().direction
            return (-d[0], -d[1], -d[2], 0.0)
        return (*(float(c) for c in self.position), 1.0)

    @classmethod
    def from_record(cls, record: dict) -> Light:
        """The light of a pack ``scene.lights`` entry (``asdict`` of a Light).

        ``type`` and ``shadow`` are checked against :data:`LIGHT_TYPES` and
        :data:`SHADOW_METHODS`, as the manifest checks them (``ValueError``).
        """
        light = _from_record(cls, record, ("position", "color", "direction"))
        if light.type not in LIGHT_TYPES:
            raise ValueError(f"light {light.name!r}: type must be one of {', '.join(LIGHT_TYPES)}; got {light.type!r}")
        if light.shadow not in SHADOW_METHODS:
            raise ValueError(f"light {light.name!r}: shadow must be one of {', '.join(SHADOW_METHODS)}; "
                             f"got {light.shadow!r}")
        return light


def range_window(distance, light_range: float):
    """KHR_lights_punctual's recommended range window at ``distance`` metres (float or array) from a light
    of ``range`` metres: clamp(1 − (d / range)⁴, 0, 1)², which multiplies the 1 / d² falloff; 1 everywhere
    for ``range`` 0 (unbounded)."""
    if light_range <= 0.0:
        return 1.0 if isinstance(distance, float) else distance * 0.0 + 1.0
    t = 1.0 - (distance / light_range) ** 4
    t = min(max(t, 0.0), 1.0) if isinstance(t, float) else t.clip(0.0, 1.0)
    return t * t


def spot_falloff(cos_angle, inner_cone: float, outer_cone: float):
    """glTF's (KHR_lights_punctual) smooth cone falloff at ``cos_angle`` (the cosine between the spot's
    direction and the direction from the light to the point; float or array): 1 inside ``inner_cone``,
    0 outside ``outer_cone`` (degrees), ``t²`` between with t linear in the cosine."""
    scale, offset = spot_cone(inner_cone, outer_cone)
    t = cos_angle * scale + offset
    t = min(max(t, 0.0), 1.0) if isinstance(t, float) else t.clip(0.0, 1.0)
    return t * t


def spot_cone(inner_cone: float, outer_cone: float) -> tuple[float, float]:
    """(scale, offset) of :func:`spot_falloff`: t = cos · scale + offset, scale = 1 / max(1e-3, cos inner −
    cos outer), offset = −cos outer · scale (the shaders' ``u_spot_cone``)."""
    cos_outer = math.cos(math.radians(outer_cone))
    cos_inner = math.cos(math.radians(inner_cone))
    scale = 1.0 / max(1e-3, cos_inner - cos_outer)
    return scale, -cos_outer * scale


@dataclass(frozen=True)
class View:
    """A camera. ``eye``, ``target``, ``up`` (3,) world metres; ``fov`` vertical degrees;
    ``near`` metres (the far plane is at infinity)."""

    name: str
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    fov: float = 50.0
    near: float = 0.05

    @classmethod
    def from_record(cls, record: dict) -> View:
        """The view of a pack ``scene.views`` entry (``asdict`` of a View)."""
        return _from_record(cls, record, ("eye", "target", "up"))


@dataclass(frozen=True)
class Material:
    """Metallic/roughness material.

    ``base_color`` (3,) linear RGB in [0, 1] (multiplies the map); ``metallic``
    and perceptual ``roughness`` in [0, 1]. Each map is a texture key (a pack
    section name, ``Scene.textures`` key) or ``None``: ``base_color_map`` sRGB
    RGBA8, ``metallic_roughness_map`` glTF packing (G rough, B metal),
    ``normal_map`` tangent space, +Y up (OpenGL).

    Alpha (glTF ``alphaMode``): the coverage is ``base_alpha`` (the base colour
    factor's alpha, [0, 1]) × the base colour map's alpha (level 0, bilinear).
    ``alpha_mode`` is one of :data:`ALPHA_MODES`: ``"MASK"`` cuts out every
    point whose coverage is below ``alpha_cutoff`` (≥ 0) in the G-buffer and in
    the shadows that can take it; ``"BLEND"`` is drawn with stochastic
    (ordered-dither) coverage in the G-buffer and cut out at
    :data:`BLEND_SHADOW_CUTOFF` in the shadows. The three fields are left out of
    :meth:`record` at their defaults, so an opaque material's record is unchanged.

    Emission (glTF ``emissiveFactor``, ``emissiveTexture``,
    ``KHR_materials_emissive_strength``): the surface emits the linear
    radiance ``emissive`` × ``emissive_strength`` × the ``emissive_map``'s
    texel (sRGB RGB, decoded to linear; 1 without a map), in the scene's
    radiance units; ``emissive`` (3,) linear RGB in [0, 1], ``emissive_strength`` ≥ 0.
    Occlusion (glTF ``occlusionTexture``): the ``occlusion_map``'s R channel
    (linear) gives occlusion = 1 + ``occlusion_strength`` × (R − 1), which
    multiplies the image-based lighting only, never the lights;
    ``occlusion_strength`` in [0, 1] (without a map the occlusion is 1).
    """

    name: str
    base_color: tuple[float, float, float] = (0.8, 0.8, 0.8)
    metallic: float = 0.0
    roughness: float = 0.5
    base_color_map: str | None = None
    metallic_roughness_map: str | None = None
    normal_map: str | None = None
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    base_alpha: float = 1.0
    #: ``(slot, wrap_s, wrap_t)`` for each map that does not repeat on both axes, sorted by slot; the
    #: modes are :data:`WRAP_MODES` (s along u, t along v).
    wrap: tuple[tuple[str, str, str], ...] = ()
    emissive: tuple[float, float, float] = (0.0, 0.0, 0.0)
    emissive_strength: float = 1.0
    emissive_map: str | None = None
    occlusion_strength: float = 1.0
    occlusion_map: str | None = None

    @property
    def alpha_tested(self) -> bool:
        """Whether the material cuts out (``MASK``, or ``BLEND`` in the shadows)."""
        return self.alpha_mode != "OPAQUE"

    @property
    def shadow_cutoff(self) -> float:
        """The coverage below which a caster of this material lets light through (0: never)."""
        if self.alpha_mode == "MASK":
            return float(self.alpha_cutoff)
        return BLEND_SHADOW_CUTOFF if self.alpha_mode == "BLEND" else 0.0

    def wrap_of(self, slot: str) -> tuple[str, str]:
        """``(wrap_s, wrap_t)`` of the map in ``slot``."""
        for entry in self.wrap:
            if entry[0] == slot:
                return entry[1], entry[2]
        return "repeat", "repeat"

    @property
    def emission_scale(self) -> tuple[float, float, float]:
        """``emissive`` × ``emissive_strength``: the linear radiance the map's decoded texel multiplies."""
        return tuple(float(c) * float(self.emissive_strength) for c in self.emissive)

    def record(self) -> dict:
        """The pack's ``scene.materials[name]`` entry: the scalars, and the key of each map that is set.

        The name is the entry's key, so it is left out; so are unset maps, the alpha fields and the
        :data:`OPTIONAL_MATERIAL_FIELDS` (emission, occlusion) at their defaults, and ``wrap`` when every
        map repeats (else ``{"<slot>": [wrap_s, wrap_t]}``).
        """
        record = asdict(self)
        del record["name"]
        record["wrap"] = {slot: [s, t] for slot, s, t in self.wrap}
        alpha_defaults = {"alpha_mode": "OPAQUE", "alpha_cutoff": 0.5, "base_alpha": 1.0}
        defaults = {key: Material.__dataclass_fields__[key].default for key in OPTIONAL_MATERIAL_FIELDS}
        return {key: value for key, value in record.items()
                if (key not in TEXTURE_SLOTS or value is not None) and (key != "wrap" or value)
                and not (key in alpha_defaults and value == alpha_defaults[key])
                and not (key in defaults and _tuple_or_value(value) == _tuple_or_value(defaults[key]))}

    @classmethod
    def from_record(cls, name: str, record: dict) -> Material:
        """The material named ``name`` from its :meth:`record`."""
        if isinstance(record, dict) and isinstance(record.get("wrap"), dict):
            record = {**record, "wrap": tuple((slot, *modes) for slot, modes in sorted(record["wrap"].items()))}
        return _from_record(cls, {**record, "name": name}, ("base_color", "emissive"))


def _tuple_or_value(value):
    """A list or tuple as a tuple of floats (so that (0, 0, 0) and [0.0, 0.0, 0.0] compare equal), else the value."""
    return tuple(float(v) for v in value) if isinstance(value, (list, tuple)) else value
