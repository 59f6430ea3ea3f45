"""Per-roughness-bin and per-material measurement of the SSR ``reflection`` AOV (issue 18).

One view of one scene (tests/support/ssr_scenes.py) is rendered pass by pass with
:class:`tests.support.ssr_frame.Frame`; :func:`measure_view` then returns, per roughness bin
and per material:

- the relative error (:func:`ssr_reference.reflection_error`: Σ|a − b| / Σ|b|) of ``reflection``
  with SSR and with the cube alone (SSR off) against :func:`ssr_reference.glossy_reference`
  on ≤ ``pixels`` pixels whose lobe has < 5 % of its weight below the horizon;
- the reference's on-screen lobe fraction and the SSR mask (reflection alpha), means over the
  same pixels;
- "no-hit exactness": over every pixel of the bin where SSR found nothing (reflection alpha ==
  0), Σ|reflection − cube| / Σ|cube|, cube the SSR-off reflection (= env_specular / (F0·A + B),
  the split sum's own term, tests/test_ssr.py::test_ssr_off_beauty_equals_lit);
- the mirror precision / recall (:func:`ssr_reference.mirror_metrics`, "inside" = away from
  the outer 2 % of the frame) on the mirror pixels (traced, roughness < :data:`MIRROR_MAX`).

Nothing is averaged across bins or materials: every row stands apart.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from penumbra_core.render_settings import SSRSettings
from tests.support import ssr_reference as R
from tests.support.ssr_frame import Frame

#: the roughness bins of issue 18 (perceptual roughness, [lo, hi) as :func:`ssr_reference.reflection_error`)
GLOSSY_BINS = ((0.1, 0.2), (0.2, 0.35), (0.35, 0.5))
#: pixels below this roughness are the mirror ones (the mirror strip / floor is 0.02)
MIRROR_MAX = 0.05
#: judged pixels keep less than this share of their lobe below the horizon
MAX_BELOW_HORIZON = 0.05
#: a bin with fewer judged pixels is printed, not judged (a glint on one of a few pixels is the bin's figure)
MIN_BIN_PIXELS = 20
#: issue 18's targets, every view: each glossy bin's error, the mirror precision and recall (issue 8's before it)
MAX_GLOSSY_ERROR = 0.05
#: a reference converged on high-contrast lobes (the demo's: hot spots, the floor's highlights seen from the box):
#: rounds of the measurement's ``samples`` until each pixel's standard error is within 2 % of its value, at most
#: 4096 samples (frame_reference); one set of 256 samples left the demo's door view 16 % off in its 0.35-0.5 bin
CONVERGED = {"tolerance": 0.02, "max_samples": 4096}
MIN_PRECISION, MIN_RECALL = 0.98, 0.95


@dataclass
class GlossyRow:
    """One roughness bin or one material of a view.

    pixels: judged pixels (reference evaluated, lobe < 5 % under the horizon); error_ssr,
    error_cube: relative errors of ``reflection`` with SSR and with the cube alone (NaN when
    ``pixels`` is 0); on_screen: the reference's mean on-screen lobe fraction; mask: the mean SSR
    mask (reflection alpha) on the same pixels; nohit_pixels: every pixel of the bin (not only the
    judged ones) where the SSR mask is 0; nohit_error: Σ|reflection − cube| / Σ|cube| over them;
    reference_noise: the reference's own expected share of the errors (ssr_reference.reference_noise),
    the figures' uncertainty.
    """

    label: str
    pixels: int
    error_ssr: float
    error_cube: float
    on_screen: float
    mask: float
    nohit_pixels: int
    nohit_error: float
    reference_noise: float = float("nan")


@dataclass
class ViewMeasurement:
    """What :func:`measure_view` returns for one (scene, view).

    bins: roughness bin (lo, hi) → :class:`GlossyRow`; materials: material name → :class:`GlossyRow`
    (the scene materials whose roughness lies in a bin, on the pixels that show them); mirror: None without mirror pixels, else
    {"pixels": traced mirror pixels, "precision", "recall", "colour_error"} of mirror_metrics' "inside".
    """

    scene: str
    view: str
    bins: dict = field(default_factory=dict)
    materials: dict = field(default_factory=dict)
    mirror: dict | None = None


def pixel_materials(frame: Frame) -> np.ndarray:
    """(H, W) object array: the material name of the mesh each covered pixel shows (None elsewhere).

    Found by casting the eye ray toward the pixel's G-buffer point with Embree against the scene's
    meshes (the triangle hit → its mesh); pixels whose ray meets nothing get None.
    """
    covered = frame.covered
    points = frame.aov["position"][..., :3][covered].astype(np.float64)
    eye = np.asarray(frame.camera.eye, np.float64)
    dirs = points - eye
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    tracer = frame.tracer()
    _, triangle = tracer.first_hit(np.broadcast_to(eye, points.shape).copy(), dirs)
    first_triangle = np.cumsum([0] + [len(m.indices) for m in frame.scene.meshes])
    mesh_index = np.searchsorted(first_triangle, triangle, side="right") - 1
    names = np.array([m.material for m in frame.scene.meshes] + [None], dtype=object)
    out = np.full(covered.shape, None, dtype=object)
    out[covered] = names[np.where(triangle >= 0, mesh_index, -1)]
    return out


def frame_reference(frame: Frame, *, samples: int = 128, pixels: int = 6000, tolerance: float | None = None,
                    max_samples: int | None = None) -> R.GlossyReference:
    """The glossy reference of a frame's glossy pixels (roughness in :data:`GLOSSY_BINS`), cached on the frame.

    ``samples`` lobe rays per pixel (≥ 128 for the issue's figures), at most ``pixels`` pixels
    (a lattice, :func:`ssr_reference.pixel_subset`). ``tolerance``: each pixel takes rounds of ``samples``
    until its standard error is within that share of its value, or it took ``max_samples``
    (:func:`ssr_reference.glossy_reference`; what high-contrast lobes need, :data:`CONVERGED`).
    """
    key = (samples, pixels, tolerance, max_samples)
    cache = frame.__dict__.setdefault("_glossy_references", {})
    if key not in cache:
        lo, hi = GLOSSY_BINS[0][0], GLOSSY_BINS[-1][1]
        glossy = frame.traced & R.in_roughness_bin(frame.roughness, lo, hi)
        cache[key] = R.glossy_reference(frame.aov["position"], frame.aov["normal"], frame.roughness, frame.camera,
                                        frame.tracer(), frame.aov["lit"], frame.scene.environment,
                                        samples=samples, pixels=pixels, covered=glossy,
                                        hit_radiance=frame.hit_shading(), tolerance=tolerance,
                                        max_samples=max_samples)
    return cache[key]


def cube_reflection(frame: Frame) -> np.ndarray:
    """(H, W, 4) float32: the ``reflection`` AOV with SSR off (the cube alone), cached on the frame."""
    if not hasattr(frame, "_cube_reflection"):
        frame._cube_reflection = frame.composite(None)[1]
    return frame._cube_reflection


def _row(label, select, judged, reflection, cube, ref, roughness) -> GlossyRow:
    bins = ((0.0, 2.0),)  # the selection is already made: one bin holding all of it
    sel = judged & select
    noise = R.reference_noise(ref, roughness, sel, bins=bins)[bins[0]]
    err_ssr = R.reflection_error(reflection, ref, roughness, sel, bins=bins)[bins[0]]
    err_cube = R.reflection_error(cube, ref, roughness, sel, bins=bins)[bins[0]]
    mask = reflection[..., 3]
    nohit = select & (mask == 0.0)
    denominator = np.abs(cube[..., :3][nohit]).sum()
    nohit_error = float(np.abs(reflection[..., :3][nohit] - cube[..., :3][nohit]).sum() / denominator) \
        if nohit.any() else float("nan")
    count = int(err_ssr["pixels"])
    return GlossyRow(label, count, err_ssr["error"], err_cube["error"],
                     float(ref.on_screen_fraction[sel].mean()) if count else float("nan"),
                     float(mask[sel].mean()) if count else float("nan"), int(nohit.sum()), nohit_error, noise)


def measure_frame(frame: Frame, ssr_settings: SSRSettings | None = None, pass_options: dict | None = None,
                  composite_options: dict | None = None, *, samples: int = 128, pixels: int = 6000,
                  scene_name: str = "", view_name: str = "",
                  max_below_horizon: float = MAX_BELOW_HORIZON, ssr_frames: int = 1,
                  reference: dict | None = None) -> ViewMeasurement:
    """:class:`ViewMeasurement` of a built frame with these SSR settings (default ``SSRSettings()``).

    ``pass_options``: keyword arguments of :class:`runtime.passes.ssr.SSRPass` (e.g.
    ``{"lobe_rays": 8}``); ``composite_options``: of :class:`ReflectionCompositePass` (e.g.
    ``{"lod_scale": 1.0}``). The reference and the cube-only reflection are cached on the frame,
    so measuring several candidates on one frame costs one composite (and one mirror trace) each.
    ``max_below_horizon``: the judged pixels keep less than this share of their lobe under the horizon
    (1.0 or more: every evaluated pixel). ``ssr_frames``: the glossy bins of a still image averaged over that
    many frames of moved lobe samples (runtime/passes/ssr/still.py; the mirror figures are one frame's).
    ``reference``: further options of :func:`frame_reference` (``{"tolerance": 0.02, "max_samples": 4096}``,
    :data:`CONVERGED`).
    """
    settings = SSRSettings() if ssr_settings is None else ssr_settings
    ref = frame_reference(frame, samples=samples, pixels=pixels, **(reference or {}))
    cube = cube_reflection(frame)
    _, reflection = frame.composite(settings, pass_options=pass_options, ssr_frames=ssr_frames,
                                    **(composite_options or {}))
    roughness = frame.roughness
    judged = ref.evaluated & ((ref.below_horizon_fraction < max_below_horizon) | (max_below_horizon >= 1.0))
    out = ViewMeasurement(scene_name or frame.scene.name, view_name)
    for lo, hi in GLOSSY_BINS:
        in_bin = frame.traced & R.in_roughness_bin(roughness, lo, hi)
        out.bins[(lo, hi)] = _row(f"{lo:g}–{hi:g}", in_bin, judged, reflection, cube, ref, roughness)
    materials = pixel_materials(frame)
    lo, hi = GLOSSY_BINS[0][0], GLOSSY_BINS[-1][1]
    glossy = frame.traced & R.in_roughness_bin(roughness, lo, hi)
    for name in sorted({m for m in materials[glossy] if m is not None}):
        if not R.in_roughness_bin(frame.scene.materials[name].roughness, lo, hi):
            continue  # an edge pixel whose eye ray grazed another mesh than the one the G-buffer shows
        out.materials[name] = _row(name, glossy & (materials == name), judged, reflection, cube, ref, roughness)
    mirror = frame.traced & (roughness < MIRROR_MAX)
    if mirror.any():
        ssr, hit, _ = frame.ssr(pass_options, **dataclasses.asdict(settings))
        reference = R.mirror_reference(frame.aov["position"], frame.aov["normal"], frame.camera,
                                       frame.tracer(), covered=mirror)
        inside = R.mirror_metrics(ssr, hit, frame.aov["lit"], reference, frame.camera, pixels_mask=mirror,
                                  hit_radiance=frame.hit_shading())["inside"]
        out.mirror = {"pixels": int(mirror.sum()), "precision": float(inside["precision"]),
                      "recall": float(inside["recall"]), "colour_error": float(inside["colour_error"])}
    return out


def measure_view(ctx, scene, view: str, ssr_settings: SSRSettings | None = None, pass_options: dict | None = None,
                 composite_options: dict | None = None, *, samples: int = 128, pixels: int = 6000) -> ViewMeasurement:
    """Build the :class:`Frame` of ``scene`` (a runtime Scene) at ``view``, :func:`measure_frame` it, release it."""
    frame = Frame(ctx, scene, view)
    try:
        return measure_frame(frame, ssr_settings, pass_options, composite_options, samples=samples, pixels=pixels,
                             scene_name=scene.name, view_name=view)
    finally:
        frame.release()


def _pct(x: float) -> str:
    return "–" if not np.isfinite(x) else f"{100 * x:.1f} %"


def _frac(x: float) -> str:
    return "–" if not np.isfinite(x) else f"{x:.3f}"


def glossy_table(measurements: list[ViewMeasurement]) -> str:
    """Markdown: one line per (scene, view, roughness bin or material)."""
    lines = ["| scene/view | bin / material | px | SSR error | ± ref | cube error | mask | on-screen (ref) | "
             "no-hit px | no-hit diff |", "|---|---|---|---|---|---|---|---|---|---|"]
    for m in measurements:
        for row in list(m.bins.values()) + list(m.materials.values()):
            lines.append(f"| {m.scene}/{m.view} | {row.label} | {row.pixels} | {_pct(row.error_ssr)} | "
                         f"{_pct(row.reference_noise)} | "
                         f"{_pct(row.error_cube)} | {_frac(row.mask)} | {_frac(row.on_screen)} | {row.nohit_pixels} | "
                         f"{_pct(row.nohit_error)} |")
    return "\n".join(lines)


def mirror_table(measurements: list[ViewMeasurement]) -> str:
    """Markdown: mirror precision / recall (inside) per (scene, view) that has mirror pixels."""
    lines = ["| scene/view | mirror px | precision | recall | colour error |", "|---|---|---|---|---|"]
    for m in measurements:
        if m.mirror is not None:
            x = m.mirror
            lines.append(f"| {m.scene}/{m.view} | {x['pixels']} | {x['precision']:.4f} | {x['recall']:.4f} | "
                         f"{x['colour_error']:.4f} |")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- spheres under the probe

#: issue 18's sphere rows: (label, metallic, base colour)
SPHERE_ROWS = (("white metal", 1.0, (1.0, 1.0, 1.0)), ("grey dielectric", 0.0, (0.5, 0.5, 0.5)))
SPHERE_ROUGHNESS = (0.05, 0.25, 0.5, 0.75, 1.0)


@dataclass
class SphereRow:
    """One sphere of :func:`measure_spheres`: mean relative luminance error (compare()) against the
    neighbour-aware reference with SSR on and off, the reference's noise, the share of its sample
    directions that meet a neighbour, and the no-hit exactness (pixels where the SSR mask is 0:
    Σ|reflection_on − reflection_off| / Σ|reflection_off|, NaN when there are none)."""

    label: str
    metallic: float
    roughness: float
    pixels: int
    error_on: float
    error_off: float
    noise: float
    neighbour_share: float
    nohit_pixels: int
    nohit_error: float
    reference_noise: float = float("nan")


def sphere_room(size: int = 64):
    """(runtime Environment, path-tracer Environment) of ``bake_room(size, sun=False)``: the two windows alone."""
    from bake import ibl
    from tests.support import path_tracer as PT
    from tests.support.path_tracer_scenes import bake_room

    environment = bake_room(size, ibl.IBLSettings(lut_size=64, lut_samples=512), sun=False)
    return environment, PT.Environment(environment.skybox[..., :3])


def measure_spheres(ctx, room=None, *, samples: int = 256, neighbour_samples: int = 64, pixels_per_sphere: int = 32,
                    stride: int = 2, ssr_settings: SSRSettings | None = None, spacing: float = 1.0) -> list[SphereRow]:
    """Each row of :data:`SPHERE_ROWS` as a line of spheres at :data:`SPHERE_ROUGHNESS`, SSR on vs off.

    ``room``: :func:`sphere_room`'s pair (built when None). Both frames are compared
    (path_tracer_scenes.compare: mean |runtime / reference − 1| of luminance per sphere) with
    :func:`path_tracer_scenes.neighbour_aware_reference` (``samples`` per strategy, the neighbours'
    radiance with ``neighbour_samples``). ``ssr_settings``: the SSR-on settings (default SSRSettings()).
    """
    from tests.support import path_tracer_scenes as PS

    environment, env = sphere_room() if room is None else room
    rows = []
    for label, metallic, colour in SPHERE_ROWS:
        frames = {on: PS.sphere_grid_frame(ctx, environment, (metallic,), SPHERE_ROUGHNESS, base_color=colour,
                                           pixels_per_sphere=pixels_per_sphere, stride=stride, spacing=spacing,
                                           ssr=(ssr_settings or SSRSettings()) if on else False)
                  for on in (True, False)}
        ref, err, hits = PS.neighbour_aware_reference(frames[False], env, samples, neighbour_samples)
        errors = {on: PS.compare(frame, ref, err) for on, frame in frames.items()}
        on_reflection, off_reflection = frames[True].reflection, frames[False].reflection
        for k, mat in enumerate(frames[False].materials):
            sel = frames[False].sphere == k
            nohit = sel & (on_reflection[:, 3] == 0.0)
            nohit_error = float(np.abs(on_reflection[nohit, :3] - off_reflection[nohit, :3]).sum()
                                / np.abs(off_reflection[nohit, :3]).sum()) if nohit.any() else float("nan")
            rows.append(SphereRow(label, mat.metallic, mat.roughness, int(sel.sum()), errors[True][k].mean,
                                  errors[False][k].mean, errors[False][k].noise,
                                  float(hits[sel].sum() / (2 * samples * sel.sum())), int(nohit.sum()), nohit_error))
    return rows


def sphere_table(rows: list[SphereRow]) -> str:
    """Markdown: one line per sphere."""
    lines = ["| sphere | roughness | px | SSR on error | SSR off error | on − off | ref. noise | dirs to neighbours | "
             "no-hit px | no-hit diff |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.label} | {r.roughness:.2f} | {r.pixels} | {_pct(r.error_on)} | {_pct(r.error_off)} | "
                     f"{100 * (r.error_on - r.error_off):+.2f} pt | {_pct(r.noise)} | {_pct(r.neighbour_share)} | "
                     f"{r.nohit_pixels} | {_pct(r.nohit_error)} |")
    return "\n".join(lines)
