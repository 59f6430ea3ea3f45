"""Frame settings a scene carries from its manifest's ``[render]`` table into the pack.

One record per feature; the manifest parser, the pack's ``scene`` record, the
runtime and the command line all use these classes, so a field is named,
defaulted and range-checked in exactly one place (docs/scene-format.md
documents them). The pack holds ``dataclasses.asdict(RenderSettings)`` under
the ``scene`` record's ``"render"`` key; :meth:`RenderSettings.from_record`
reads it back, and a pack without the key gets ``RenderSettings()``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

SSR_TRACES = ("hiz", "linear")
SSR_MIP_FILTERS = ("premultiplied", "original")
#: The most march iterations a ray may take (``SSRSettings.steps`` is in [1, SSR_MAX_STEPS]).
SSR_MAX_STEPS = 1024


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
    ``steps`` in [1, 1024], default 96: the most march iterations per ray.
    ``trace``: ``"hiz"`` (min-depth pyramid, default) or ``"linear"`` (the baseline).
    ``mip_filter``: how the reflection mip chain blurs colour and mask,
    ``"premultiplied"`` (default) or ``"original"``.
    """

    enabled: bool = True
    roughness_cutoff: float = 0.6
    max_distance: float = 20.0
    thickness: float = 0.15
    steps: int = 96
    trace: str = "hiz"
    mip_filter: str = "premultiplied"

    @classmethod
    def from_values(cls, values: dict) -> SSRSettings:
        """Settings from ``{field: value}`` (missing fields default); ``ValueError`` names a bad one.

        Integers are accepted where a number is expected and stored as float.
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown SSR setting{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}")
        for name, value in values.items():
            problem = ssr_problem(name, value)
            if problem:
                raise ValueError(f"ssr.{name}: {problem}")
        return cls(**{name: float(value) if name in _SSR_NUMBERS else value for name, value in values.items()})


#: Manifest ``[render]`` key → :class:`SSRSettings` field.
SSR_MANIFEST_KEYS = {"ssr" if f.name == "enabled" else f"ssr_{f.name}": f.name for f in fields(SSRSettings)}

_SSR_NUMBERS = ("roughness_cutoff", "max_distance", "thickness")


def ssr_problem(name: str, value: object) -> str | None:
    """Why ``value`` cannot be :class:`SSRSettings` field ``name``, or ``None`` when it can.

    The reason is worded like the rest of the manifest's errors
    (``must be > 0, got 0``), so the manifest and the pack loader both use it.
    """
    if name == "enabled":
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
    choices = {"trace": SSR_TRACES, "mip_filter": SSR_MIP_FILTERS}.get(name)
    if choices is None:
        return "is not an SSR setting"
    if value not in choices:
        return f"must be one of {', '.join(choices)}; got {value!r}"
    return None


@dataclass(frozen=True)
class RenderSettings:
    """The ``[render]`` table of a manifest."""

    ssr: SSRSettings = SSRSettings()

    def record(self) -> dict:
        """The pack's ``scene.render`` value: ``{"ssr": {field: value, ...}}``."""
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
        unknown = sorted(set(record) - {"ssr"})
        if unknown:
            raise ValueError(f"unknown render setting{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}")
        ssr = record.get("ssr", {})
        if not isinstance(ssr, dict):
            raise TypeError(f"the render record's ssr must be an object, not {type(ssr).__name__}")
        return cls(ssr=SSRSettings.from_values(ssr))
