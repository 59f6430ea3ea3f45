"""Every knob of the IBL bake, in one record that keys the environment step's cache."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from bake.ibl.prefilter import DEFAULT_LOD_OFFSET
from bake.ibl.sun import DEFAULT_MAX_RADIUS
from penumbra_core.ibl import ROUGHNESS_MAPPING


@dataclass(frozen=True)
class IBLSettings:
    """Every knob of the IBL bake; all of it is part of the environment step's cache key."""

    irradiance_size: int = 32  # M: faces of the irradiance cube
    irradiance_source: int = 32  # face size of the (clamped) radiance mip convolved into it
    smallest_mip: int = 8  # the last prefiltered specular mip has faces ≥ this
    base_samples: int = 256  # samples per texel at specular mip 1, ×2 per mip…
    max_samples: int = 1024  # …up to this
    lod_offset: float = DEFAULT_LOD_OFFSET  # added to the filtered-importance-sampling lod
    firefly_threshold: float = 16.0  # × mean brightness; texels above are integrated exactly; 0 = off
    firefly_max_texels: int = 1024  # at most this many texels are split off
    lut_size: int = 128  # S
    lut_samples: int = 1024
    # perceptual roughness of each diffuse irradiance cube (bake/ibl/diffuse.py): 0 first, 1 last,
    # closer together where the dielectric's kernel changes fastest
    diffuse_roughness: tuple[float, ...] = (0.0, 0.1, 0.2, 0.35, 0.5, 1.0)
    # the roughness ↔ mip mapping the specular chain is baked for (penumbra_core.ibl): not a knob, but
    # part of the cache key, so that a chain baked for another mapping is baked again
    roughness_mapping: str = ROUGHNESS_MAPPING
    # [environment] sun: "extract" takes the sun out of the maps (bake/ibl/sun.py), "none" leaves it;
    # the largest extent (degrees) of a region that counts as a sun
    sun: str = "none"
    sun_max_radius: float = DEFAULT_MAX_RADIUS

    def as_dict(self) -> dict:
        return asdict(self)
