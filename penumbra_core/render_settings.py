"""Frame settings a scene carries from its manifest's ``[render]`` table into the pack.

One record per feature; the manifest parser, the pack's ``scene`` record, the
runtime and the command line all use these classes, so a field is named and
defaulted in exactly one place (docs/scene-format.md documents them).
"""

from __future__ import annotations

from dataclasses import dataclass

SSR_TRACES = ("hiz", "linear")
SSR_MIP_FILTERS = ("premultiplied", "original")


@dataclass(frozen=True)
class SSRSettings:
    """Glossy screen-space reflections (docs/ssr.md).

    ``roughness_cutoff``: pixels whose perceptual roughness is at or above it
    send no ray (their reflection is the prefiltered cube alone).
    ``max_distance``: metres a ray may travel in world space.
    ``thickness``: metres of linear view depth a depth-buffer surface is
    assumed to extend behind itself; a ray passing further behind misses it.
    ``steps``: the most march iterations per ray.
    ``trace``: ``"hiz"`` (min-depth pyramid) or ``"linear"`` (the baseline).
    ``mip_filter``: how the reflection mip chain blurs colour and mask.
    """

    enabled: bool = True
    roughness_cutoff: float = 0.6
    max_distance: float = 20.0
    thickness: float = 0.15
    steps: int = 96
    trace: str = "hiz"
    mip_filter: str = "premultiplied"


@dataclass(frozen=True)
class RenderSettings:
    """The ``[render]`` table of a manifest."""

    ssr: SSRSettings = SSRSettings()
