"""The default shadow method of the lights of a scene with alpha-tested casters (docs/hard-shadows.md, "Cut-outs").

A shadow volume is extruded from a caster's silhouette edges, so it cannot let
light through a hole that only the material's alpha makes: ``volume``, ``soft``
and ``wedge`` shadow an alpha-tested caster (a ``MASK`` or ``BLEND`` material)
as if it were opaque. ``map``, ``pcss`` and ``izb`` cut it out. When any
caster of the scene is alpha-tested, every light whose shadow method was not
given (the manifest's ``shadow`` key of a ``[[lights]]`` entry, an imported
light's ``[shadows]`` entry) gets :data:`CUTOUT_DEFAULT` instead of the
volume; a light that asks for a method that cannot cut out gets one warning
line for all of them.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

#: The method a light gets by default in a scene with alpha-tested casters: the shadow map (every light
#: type, the cheapest of the three that cut out, and the one PCSS shares).
CUTOUT_DEFAULT = "map"
#: The methods that cannot cut out an alpha-tested caster (they extrude silhouettes).
VOLUME_METHODS = ("volume", "soft", "wedge")


def alpha_tested_casters(materials: dict, objects) -> list[str]:
    """Names of the objects that cast and whose material (``materials``: name → MaterialSpec) is alpha-tested."""
    return [obj.name for obj in objects
            if obj.caster is not None and obj.material in materials
            and materials[obj.material].material.alpha_tested]


def apply(source: Path, materials: dict, objects, lights, explicit: set[str]) -> tuple[tuple, tuple[str, ...]]:
    """(lights, warnings): ``lights`` with :data:`CUTOUT_DEFAULT` for each light not in ``explicit`` (the
    names whose method the manifest gave) when the scene has alpha-tested casters; one warning naming the
    explicit lights whose method cannot cut them out."""
    cutouts = alpha_tested_casters(materials, objects)
    if not cutouts:
        return tuple(lights), ()
    out, refused = [], []
    for light in lights:
        if light.name not in explicit:
            light = replace(light, shadow=CUTOUT_DEFAULT)
        elif light.shadow in VOLUME_METHODS:
            refused.append(f"{light.name} ({light.shadow})")
        out.append(light)
    warnings = ()
    if refused:
        warnings = (f"{source}: the casters {', '.join(cutouts)} are alpha-tested, which shadow volumes cannot cut "
                    f"out: {', '.join(refused)} shadow them opaque (map, pcss or izb cut them out)",)
    return tuple(out), warnings
