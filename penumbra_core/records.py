"""The scene records the manifest, the pack and the runtime share: lights, views, materials.

One definition each: ``bake.manifest`` parses ``[[lights]]`` and ``[[views]]``
straight into :class:`Light` and :class:`View`, the bake writes them into the
pack's ``scene`` JSON record with :func:`dataclasses.asdict` (and
:meth:`Material.record`), and ``runtime.scene.load_scene`` reads them back with
``from_record``. Defaults here are the manifest's defaults
(docs/scene-format.md); everything is world space, metres, linear RGB.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

#: Every shadow method a light may name (manifest ``shadow``, ``--shadow LIGHT=METHOD``).
SHADOW_METHODS = ("volume", "soft", "wedge", "izb", "map", "pcss", "none")
#: Every light type: a point, or a sphere of ``radius`` > 0 (an area light).
LIGHT_TYPES = ("point", "sphere")
#: The texture slots of a material, in the order the manifest documents them.
TEXTURE_SLOTS = ("base_color_map", "metallic_roughness_map", "normal_map")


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

    ``intensity``: radiant intensity scale, radiance at distance d is
    ``color · intensity / d²``; ``radius`` metres, > 0 for ``"sphere"``;
    ``shadow`` one of :data:`SHADOW_METHODS`; ``particles`` > 0 makes the demo
    draw the light as that many particles.
    """

    name: str
    type: str = "point"
    position: tuple[float, float, float] = (0.0, 3.0, 0.0)
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 50.0
    radius: float = 0.0
    shadow: str = "volume"
    particles: int = 0

    @classmethod
    def from_record(cls, record: dict) -> Light:
        """The light of a pack ``scene.lights`` entry (``asdict`` of a Light).

        ``type`` and ``shadow`` are checked against :data:`LIGHT_TYPES` and
        :data:`SHADOW_METHODS`, as the manifest checks them (``ValueError``).
        """
        light = _from_record(cls, record, ("position", "color"))
        if light.type not in LIGHT_TYPES:
            raise ValueError(f"light {light.name!r}: type must be one of {', '.join(LIGHT_TYPES)}; got {light.type!r}")
        if light.shadow not in SHADOW_METHODS:
            raise ValueError(f"light {light.name!r}: shadow must be one of {', '.join(SHADOW_METHODS)}; "
                             f"got {light.shadow!r}")
        return light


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
    """

    name: str
    base_color: tuple[float, float, float] = (0.8, 0.8, 0.8)
    metallic: float = 0.0
    roughness: float = 0.5
    base_color_map: str | None = None
    metallic_roughness_map: str | None = None
    normal_map: str | None = None

    def record(self) -> dict:
        """The pack's ``scene.materials[name]`` entry: the scalars, and the key of each map that is set.

        The name is the entry's key, so it is left out; so are unset maps.
        """
        record = asdict(self)
        del record["name"]
        return {key: value for key, value in record.items() if key not in TEXTURE_SLOTS or value is not None}

    @classmethod
    def from_record(cls, name: str, record: dict) -> Material:
        """The material named ``name`` from its :meth:`record`."""
        return _from_record(cls, {**record, "name": name}, ("base_color",))
