"""Frame settings a scene carries from its manifest's ``[render]`` table into the pack.

One record per feature; the manifest parser, the pack's ``scene`` record, the
runtime and the command line all use these classes, so a field is named,
defaulted and range-checked in exactly one place (docs/scene-format.md
documents them). The pack holds ``dataclasses.asdict(RenderSettings)`` under
the ``scene`` record's ``"render"`` key; :meth:`RenderSettings.from_record`
reads it back, and a pack without the key (or without its ``"ibl"`` part, from
before the importance-sampled specular) gets the defaults.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

SSR_TRACES = ("hiz", "linear")
SSR_MIP_FILTERS = ("premultiplied", "original")
#: The most march iterations a ray may take (``SSRSettings.steps`` is in [1, SSR_MAX_STEPS]).
SSR_MAX_STEPS = 1024
#: The longest reuse period over frames (``SSRSettings.temporal_frames`` is in [1, SSR_MAX_TEMPORAL_FRAMES]).
SSR_MAX_TEMPORAL_FRAMES = 16
#: How the lighting integrates the environment's specular term (``IBLSpecularSettings.specular``).
IBL_SPECULAR_METHODS = ("split_sum", "importance")
#: The most environment samples a pixel may take (``IBLSpecularSettings.samples`` is in [1, IBL_MAX_SAMPLES]).
IBL_MAX_SAMPLES = 256


#: the window's still image (``penumbra demo/view --ssr-frames``, ``Renderer.still_frames``): frames of moved lobe
#: samples averaged while the camera stands still (docs/ssr.md, "A still image that converges": 16 take the demo's
#: 0.1-0.2 bin within 5 % on every view)
WINDOW_STILL_FRAMES = 16


@dataclass(frozen=True)
class SSRSettings:
    """Glossy screen-space reflections (docs/ssr.md).

    ``enabled``: manifest ``ssr``, default true.
    ``roughness_cutoff`` in (0, 1], default 0.6: pixels whose perceptual
    roughness is at or above it send no ray (their reflection is the
    prefiltered cube alone).
    ``max_distance`` > 0, default 20: metres a ray may travel in world space.
    ``thickness`` > 0, default 0.15: metres of linear view depth a
    depth-buffer surface is assumed to extend behind itself; a ray passing
    further behind misses it.
    ``back_layer``, default false: draw the scene a second time for the
    nearest surface behind each visible one (its back, for a closed object),
    which then bounds the surface instead of ``thickness`` where there is one
    (runtime/passes/ssr/back_depth.py).
    ``steps`` in [1, 1024], default 96: the most march iterations per ray.
    ``trace``: ``"hiz"`` (min-depth pyramid, default) or ``"linear"`` (the baseline).
    ``mip_filter``: how the reflection mip chain blurs colour and mask,
    ``"premultiplied"`` (default) or ``"original"``.
    ``temporal_frames`` in [1, 16], default 4: each pixel that sends rays traces and resolves them once
    every this many frames and reuses its previous result in between where that is still valid
    (docs/ssr.md, "Reuse over frames"); 1: every pixel every frame.
    """

    enabled: bool = True
    roughness_cutoff: float = 0.6
    max_distance: float = 20.0
    thickness: float = 0.15
    back_layer: bool = False
    steps: int = 96
    trace: str = "hiz"
    mip_filter: str = "premultiplied"
    temporal_frames: int = 4

    @classmethod
    def from_values(cls, values: dict) -> SSRSettings:
        """Settings from ``{field: value}`` (missing fields default); ``ValueError`` names a bad one.

        Integers are accepted where a number is expected and stored as float.
        """
        _check_values(cls, values, "SSR", "ssr", ssr_problem)
        return cls(**{name: float(value) if name in _SSR_NUMBERS else value for name, value in values.items()})


def _check_values(cls, values: dict, label: str, prefix: str, problem_of) -> None:
    """``ValueError`` naming the first unknown field of ``cls`` in ``values``, or the first bad value
    (``problem_of(name, value)`` says why, as :func:`ssr_problem` does)."""
    unknown = sorted(set(values) - {f.name for f in fields(cls)})
    if unknown:
        raise ValueError(f"unknown {label} setting{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}")
    for name, value in values.items():
        problem = problem_of(name, value)
        if problem:
            raise ValueError(f"{prefix}.{name}: {problem}")


#: Manifest ``[render]`` key → :class:`SSRSettings` field.
SSR_MANIFEST_KEYS = {"ssr" if f.name == "enabled" else f"ssr_{f.name}": f.name for f in fields(SSRSettings)}

_SSR_NUMBERS = ("roughness_cutoff", "max_distance", "thickness")


def ssr_problem(name: str, value: object) -> str | None:
    """Why ``value`` cannot be :class:`SSRSettings` field ``name``, or ``None`` when it can.

    The reason is worded like the rest of the manifest's errors
    (``must be > 0, got 0``), so the manifest and the pack loader both use it.
    """
    if name in ("enabled", "back_layer"):
        return None if isinstance(value, bool) else f"must be true or false, got {value!r}"
    if name in _SSR_NUMBERS:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"must be a number, got {value!r}"
        if not math.isfinite(value):
            return f"must be finite, got {value}"
        if name == "roughness_cutoff" and not 0.0 < value <= 1.0:
            return f"must be in (0, 1], got {value:g}"
        if name != "roughness_cutoff" and value <= 0.0:
            return f"must be > 0, got {value:g}"
        return None
    if name == "steps":
        if isinstance(value, bool) or not isinstance(value, int):
            return f"must be an integer, got {value!r}"
        return None if 1 <= value <= SSR_MAX_STEPS else f"must be in [1, {SSR_MAX_STEPS}], got {value}"
    if name == "temporal_frames":
        if isinstance(value, bool) or not isinstance(value, int):
            return f"must be an integer, got {value!r}"
        return None if 1 <= value <= SSR_MAX_TEMPORAL_FRAMES \
            else f"must be in [1, {SSR_MAX_TEMPORAL_FRAMES}], got {value}"
    choices = {"trace": SSR_TRACES, "mip_filter": SSR_MIP_FILTERS}.get(name)
    if choices is None:
        return "is not an SSR setting"
    if value not in choices:
        return f"must be one of {', '.join(choices)}; got {value!r}"
    return None


@dataclass(frozen=True)
class IBLSpecularSettings:
    """The environment's specular term (docs/runtime.md, "Filtered importance sampling").

    ``specular``: manifest ``ibl_specular``, ``"split_sum"`` (default: the
    prefiltered cube at one lod along the dominant direction) or
    ``"importance"`` (filtered importance sampling of the box-filtered
    radiance cube, ``samples`` GGX visible-normal samples a pixel).
    ``samples``: manifest ``ibl_samples``, in [1, 256], default 32; used by
    ``"importance"`` only.
    """

    specular: str = "split_sum"
    samples: int = 32

    @classmethod
    def from_values(cls, values: dict) -> IBLSpecularSettings:
        """Settings from ``{field: value}`` (missing fields default); ``ValueError`` names a bad one."""
        _check_values(cls, values, "IBL", "ibl", ibl_problem)
        return cls(**values)

    def overridden(self, specular: str | None = None, samples: int | None = None) -> IBLSpecularSettings:
        """These settings with ``specular`` / ``samples`` put in where given (the command line's
        ``--ibl-specular`` / ``--ibl-samples``); ``ValueError`` names a bad one."""
        given = {name: value for name, value in (("specular", specular), ("samples", samples)) if value is not None}
        return type(self).from_values({**asdict(self), **given})

    def toggled(self) -> IBLSpecularSettings:
        """The other method, the sample count kept (the demo window's G key)."""
        other = "importance" if self.specular == "split_sum" else "split_sum"
        return type(self)(specular=other, samples=self.samples)

    def label(self) -> str:
        return "split sum" if self.specular == "split_sum" else f"importance, {self.samples} samples"


#: Manifest ``[render]`` key → :class:`IBLSpecularSettings` field.
IBL_MANIFEST_KEYS = {f"ibl_{f.name}": f.name for f in fields(IBLSpecularSettings)}


def ibl_problem(name: str, value: object) -> str | None:
    """Why ``value`` cannot be :class:`IBLSpecularSettings` field ``name``, or ``None`` when it can
    (worded like :func:`ssr_problem`)."""
    if name == "samples":
        if isinstance(value, bool) or not isinstance(value, int):
            return f"must be an integer, got {value!r}"
        return None if 1 <= value <= IBL_MAX_SAMPLES else f"must be in [1, {IBL_MAX_SAMPLES}], got {value}"
    if name != "specular":
        return "is not an IBL setting"
    if value not in IBL_SPECULAR_METHODS:
        return f"must be one of {', '.join(IBL_SPECULAR_METHODS)}; got {value!r}"
    return None


@dataclass(frozen=True)
class RenderSettings:
    """The ``[render]`` table of a manifest."""

    ssr: SSRSettings = SSRSettings()
    ibl: IBLSpecularSettings = IBLSpecularSettings()

    def record(self) -> dict:
        """The pack's ``scene.render`` value: ``{"ssr": {field: value, ...}, "ibl": {field: value, ...}}``."""
        return asdict(self)

    @classmethod
    def from_record(cls, record: dict | None) -> RenderSettings:
        """Settings from a pack's ``scene.render`` value; ``None`` (an older pack) gives the defaults.

        Raises ``ValueError`` (unknown key, bad value) or ``TypeError`` (not an object).
        """
        if record is None:
            return cls()
        if not isinstance(record, dict):
            raise TypeError(f"the render record must be an object, not {type(record).__name__}")
        unknown = sorted(set(record) - {"ssr", "ibl"})
        if unknown:
            raise ValueError(f"unknown render setting{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}")
        tables = {}
        for key in ("ssr", "ibl"):
            tables[key] = record.get(key, {})
            if not isinstance(tables[key], dict):
                raise TypeError(f"the render record's {key} must be an object, not {type(tables[key]).__name__}")
        return cls(ssr=SSRSettings.from_values(tables["ssr"]), ibl=IBLSpecularSettings.from_values(tables["ibl"]))
