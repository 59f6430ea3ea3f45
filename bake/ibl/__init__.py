"""Image-based lighting bake: pure numpy functions on in-memory arrays (docs/ibl.md).

Nothing here touches a file. Conventions come from :mod:`penumbra_core.ibl`
(cube face order and texel directions, the roughness ↔ mip mapping) and
:class:`runtime.scene.Environment` documents what each map holds:

- cubes are (6, n, n, C) arrays in face order +X −X +Y −Y +Z −Z, texel
  (i, j) of face f looking along ``face_directions(n)[f, i, j]``;
- radiance is linear, never divided by π; the irradiance cube holds E/π;
- mip m of the prefiltered specular chain holds perceptual roughness
  m / (levels − 1), GGX α = roughness²;
- every sample set is deterministic (Hammersley), so two bakes give the same
  bytes.

One module per concept; this package re-exports their public names, so
``from bake.ibl import X`` and ``ibl.X`` work whichever module defines X:

=============== ==================================================================
``cube``        face axes, texel solid angles, seamless padded lookups (CubeChain)
``projection``  equirect and cube crosses → cube, cube → equirect
``mips``        the solid-angle-weighted box mip chain
``sh``          SH9 projection and irradiance evaluation
``bright``      the firefly split (bright texels integrated exactly)
``irradiance``  the E/π cube by direct cosine convolution
``ggx``         Hammersley points, GGX D and half vectors, tangent frames
``prefilter``   the GGX-prefiltered specular chain
``lut``         the split-sum BRDF LUT
``settings``    IBLSettings, every knob of the environment step
``sun``         sun extraction: the dominant compact bright region as a directional light
``studio``      the neutral studio environment made by code (``map = "studio"``)
=============== ==================================================================
"""

from bake.ibl.bright import BrightTexels, mean_brightness, split_bright
from bake.ibl.cube import CubeChain, direction_to_face, face_axes, pad_cube
from bake.ibl.ggx import ggx_d, ggx_half_vectors, hammersley, tangent_frames
from bake.ibl.diffuse import diffuse_cubes, diffuse_kernels
from bake.ibl.irradiance import irradiance_cube, zonal_cubes
from bake.ibl.lut import brdf_lut, ggx_visible_normals, smith_ggx_correlated_vis, smith_lambda
from bake.ibl.mips import box_mip_chain
from bake.ibl.prefilter import (
    DEFAULT_LOD_OFFSET,
    SpecularSamples,
    bright_specular,
    ggx_lobe_norm,
    prefilter_chain,
    prefilter_specular,
    specular_levels,
    specular_sample_count,
    specular_samples,
)
from bake.ibl.projection import (
    CROSS_LAYOUTS,
    cross_directions,
    cross_to_cube,
    cube_to_equirect,
    direction_to_equirect,
    environment_layout,
    environment_to_cube,
    equirect_direction,
    equirect_directions,
    equirect_supersampling,
    equirect_to_cube,
    sample_equirect,
)
from bake.ibl.settings import IBLSettings
from bake.ibl.studio import (STUDIO_CUBE_SIZE, STUDIO_HEIGHT, STUDIO_VERSION, studio_equirect, studio_irradiance,
                             studio_radiance)
from bake.ibl.sun import Sun, SunExtraction, extract_sun
from bake.ibl.sh import SH_BANDS, SH_CONSTANTS, SH_COSINE_LOBE, project_sh9, sh9_basis, sh9_irradiance
from penumbra_core.ibl import FACE_AXES, face_directions, roughness_for_mip, texel_solid_angles

__all__ = [
    "BrightTexels", "mean_brightness", "split_bright",
    "CubeChain", "direction_to_face", "face_axes", "pad_cube", "texel_solid_angles",
    "ggx_d", "ggx_half_vectors", "hammersley", "tangent_frames",
    "diffuse_cubes", "diffuse_kernels",
    "irradiance_cube", "zonal_cubes",
    "brdf_lut", "ggx_visible_normals", "smith_ggx_correlated_vis", "smith_lambda",
    "box_mip_chain",
    "DEFAULT_LOD_OFFSET", "SpecularSamples", "bright_specular", "ggx_lobe_norm", "prefilter_chain",
    "prefilter_specular", "specular_levels", "specular_sample_count", "specular_samples",
    "CROSS_LAYOUTS", "cross_directions", "cross_to_cube", "cube_to_equirect", "direction_to_equirect",
    "environment_layout", "environment_to_cube", "equirect_direction", "equirect_directions",
    "equirect_supersampling", "equirect_to_cube", "sample_equirect",
    "IBLSettings",
    "Sun", "SunExtraction", "extract_sun",
    "SH_BANDS", "SH_CONSTANTS", "SH_COSINE_LOBE", "project_sh9", "sh9_basis", "sh9_irradiance",
    "FACE_AXES", "face_directions", "roughness_for_mip",
]
