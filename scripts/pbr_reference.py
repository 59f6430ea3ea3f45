"""Hold the lighting against the Monte-Carlo reference: the full sphere grid (docs/runtime.md tables).

    .venv/bin/python -m scripts.pbr_reference            # full: 3 metallic × 8 roughness, 128² probe, 1024 spp
    .venv/bin/python -m scripts.pbr_reference --small    # what tests/test_pbr_reference.py runs
    .venv/bin/python -m scripts.pbr_reference --model v1 # against the BRDF before issue 10
    .venv/bin/python -m scripts.pbr_reference --ibl split_sum importance --ibl-samples 16 32 64
                                                         # the environment specular both ways, one reference
    .venv/bin/python -m scripts.pbr_reference --spheres issue18 --ibl split_sum importance --ibl-samples 64
                                                         # issue 18's spheres: white metal (F0 = 1) and grey
                                                         # dielectric at roughness 0.05, 0.25, 0.5, 0.75, 1
    .venv/bin/python -m scripts.pbr_reference --small --sun-extract --probe sky
                                                         # the whole probe's split sum against the sun
                                                         # extracted as a directional light (docs/ibl.md)

Prints one markdown table per scene (environment, point light) and the summary
(mean over spheres, metals, dielectrics, N·V < 0.3). With several ``--ibl``
methods (and ``--ibl-samples`` counts for ``importance``) every configuration is
rendered and held against the same reference, then a side-by-side table
(mean / p95 / N·V < 0.3 per sphere) and the summaries follow. ``--out`` writes
the beauty and the reference as EXR for a look.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bake import ibl
from penumbra_core.render_settings import IBL_SPECULAR_METHODS, IBLSpecularSettings
from runtime.gl.context import create_context
from runtime.scene import Light
from tests.support import path_tracer as PT
from tests.support import path_tracer_scenes as S
from tests.support import ssr_measure as M

FULL = dict(metallic=(0.0, 0.5, 1.0), roughness=(0.02, 0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0), cube=128,
            samples=1024, pixels=40, stride=1, lut=(128, 1024))
SMALL = dict(metallic=(0.0, 1.0), roughness=(0.05, 0.2, 0.5, 1.0), cube=64, samples=256, pixels=32, stride=2,
             lut=(64, 512))
#: Issue 18's spheres in place of the grid's (tests/support/ssr_measure.py: rows white metal, F0 = 1, and grey
#: dielectric, base colour 0.5; roughness 0.05, 0.25, 0.5, 0.75, 1).
ISSUE18_SPHERES = dict(metallic=tuple(m for _, m, _ in M.SPHERE_ROWS),
                       base_color=tuple(c for _, _, c in M.SPHERE_ROWS), roughness=M.SPHERE_ROUGHNESS)
LIGHT = Light("key", position=(3.0, 4.0, 8.0), color=(1.0, 0.95, 0.9), intensity=150.0, shadow="none")


def summary(rows) -> dict:
    metals = [r for r in rows if r.material.metallic == 1.0]
    diel = [r for r in rows if r.material.metallic == 0.0]
    low = [r.bands[S.NV_BANDS[0]] for r in rows if r.band_pixels[S.NV_BANDS[0]]]
    return dict(all=np.mean([r.mean for r in rows]), metal_max=max(r.mean for r in metals),
                metal=np.mean([r.mean for r in metals]), dielectric=np.mean([r.mean for r in diel]),
                noise=np.mean([r.noise for r in rows]), grazing=np.mean(low), grazing_max=max(low))


def label_of(settings: IBLSpecularSettings) -> str:
    """A column name: ``split sum`` or ``importance N``."""
    return "split sum" if settings.specular == "split_sum" else f"importance {settings.samples}"


def configurations(methods, samples) -> list[IBLSpecularSettings]:
    """The environment-specular settings to compare: each method, ``importance`` at each sample count."""
    out = []
    for method in methods:
        if method == "importance":
            out += [IBLSpecularSettings(specular="importance", samples=int(n)) for n in samples]
        else:
            out.append(IBLSpecularSettings(specular=method))
    return out


def side_by_side(results: dict[str, list]) -> str:
    """Markdown: per sphere, mean / p95 / N·V < 0.3 of each configuration, then the reference noise."""
    labels = list(results)
    first = results[labels[0]]
    lines = ["| metallic | roughness | " + " | ".join(labels) + " | ref. noise |",
             "|---|---|" + "---|" * len(labels) + "---|"]
    for k, row in enumerate(first):
        cells = []
        for label in labels:
            r = results[label][k]
            low = r.bands[S.NV_BANDS[0]]
            cells.append(f"{100 * r.mean:.1f} % / {100 * r.p95:.1f} % / "
                         + ("—" if np.isnan(low) else f"{100 * low:.1f} %"))
        lines.append(f"| {row.material.metallic:g} | {row.material.roughness:g} | " + " | ".join(cells)
                     + f" | {100 * row.noise:.1f} % |")
    return "\n".join(lines)


def run_sun(config: dict, probe: str = "room", log=print) -> dict:
    """The split sum of the whole probe (``room`` or ``sky``: tests/support/path_tracer_scenes.py) against the
    sun extracted (bake/ibl/sun.py) and lit as a directional light (visibility 1) over the remainder's maps,
    both held against the path tracer of the original probe; returns ``{label: rows}``."""
    radiance = S.sky_radiance if probe == "sky" else S.room_radiance
    ctx = create_context()
    try:
        settings = ibl.IBLSettings(lut_size=config["lut"][0], lut_samples=config["lut"][1])
        cube = S.room_cube(config["cube"], radiance=radiance)
        before = S.bake_cube(cube, settings)
        after, light = S.bake_room_extracted(config["cube"], settings, radiance=radiance)
        log(f"{probe} probe, {config['cube']}² cube: sun direction {np.round(light.direction, 4).tolist()}, "
            f"angular radius {light.angular_radius:.3f}°, intensity {light.intensity:.4g} × {np.round(light.color, 3).tolist()}")
        grid = dict(metallic=config["metallic"], roughness=config["roughness"], pixels_per_sphere=config["pixels"],
                    stride=config["stride"])
        frames = {"whole probe": S.sphere_grid_frame(ctx, before, **grid),
                  "sun extracted": S.sphere_grid_frame(ctx, after, lights=[light], **grid)}
        ref, err = S.reference(frames["whole probe"], PT.Environment(cube), config["samples"])
        results = {label: S.compare(frame, ref, err) for label, frame in frames.items()}
        for label, rows in results.items():
            log(S.table(rows, f"\n{probe} probe, {label}"))
            log("summary: " + ", ".join(f"{k} {100 * v:.1f} %" for k, v in summary(rows).items()))
        log("\nmean / p95 / N·V < 0.3 side by side\n" + side_by_side(results))
        return results
    finally:
        ctx.release()


def run(config: dict, model: str = "v2", out=None, log=print, sun: bool = True, ibl_specular=None,
        point_light: bool = True):
    """Render the grid with each of ``ibl_specular`` (default: the split sum alone) and hold every one
    against one reference; returns ``{"environment": {label: rows}, "point light": rows}``."""
    ibl_specular = list(ibl_specular or [IBLSpecularSettings()])
    ctx = create_context()
    try:
        started = time.perf_counter()
        settings = ibl.IBLSettings(lut_size=config["lut"][0], lut_samples=config["lut"][1])
        environment = S.bake_room(config["cube"], settings, sun=sun)
        log(f"bake {config['cube']}² probe ({'windows and sun' if sun else 'windows'}), {len(environment.specular)} mips: "
            f"{time.perf_counter() - started:.1f} s")
        env = PT.Environment(environment.skybox[..., :3])
        grid = dict(metallic=config["metallic"], roughness=config["roughness"], pixels_per_sphere=config["pixels"],
                    stride=config["stride"], base_color=config.get("base_color", (0.8, 0.8, 0.8)))
        results = {"environment": {}}
        frames = {label_of(s): S.sphere_grid_frame(ctx, environment, ibl_specular=s, **grid) for s in ibl_specular}
        started = time.perf_counter()
        first = next(iter(frames.values()))
        ref, err = S.reference(first, env, config["samples"], model)
        log(f"\nenvironment reference ({model}): {time.perf_counter() - started:.1f} s")
        for label, frame in frames.items():
            assert np.array_equal(frame.n, first.n) and np.array_equal(frame.v, first.v)  # the same pixels
            rows = S.compare(frame, ref, err)
            results["environment"][label] = rows
            log(S.table(rows, f"\nenvironment, {label}"))
            log("summary: " + ", ".join(f"{k} {100 * v:.1f} %" for k, v in summary(rows).items()))
            if out is not None:
                from runtime.render import write_aov
                write_aov(out, "beauty", frame.image, stem=f"reference_environment_{label.replace(' ', '_')}_runtime")
        if len(frames) > 1:
            log("\nenvironment, mean / p95 / N·V < 0.3 side by side\n" + side_by_side(results["environment"]))
            log("\n| summary | " + " | ".join(results["environment"]) + " |\n|---|" + "---|" * len(frames))
            sums = {label: summary(rows) for label, rows in results["environment"].items()}
            for key, name in (("all", "all spheres, mean"), ("metal", "metals, mean"), ("metal_max", "worst metal"),
                              ("dielectric", "dielectrics, mean"), ("grazing", "N·V < 0.3, mean"),
                              ("grazing_max", "N·V < 0.3, worst sphere"), ("noise", "reference noise")):
                log(f"| {name} | " + " | ".join(f"{100 * s[key]:.1f} %" for s in sums.values()) + " |")
        if point_light:
            started = time.perf_counter()
            frame = S.sphere_grid_frame(ctx, None, lights=[LIGHT], **grid)
            ref, err = S.reference(frame, None, config["samples"], model, lights=[LIGHT])
            rows = S.compare(frame, ref, err)
            results["point light"] = rows
            log(S.table(rows, f"\npoint light ({model} reference, {time.perf_counter() - started:.1f} s)"))
            log("summary: " + ", ".join(f"{k} {100 * v:.1f} %" for k, v in summary(rows).items()))
        return results
    finally:
        ctx.release()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--small", action="store_true")
    parser.add_argument("--model", default="v2", choices=("v1", "v2"))
    parser.add_argument("--samples", type=int, help="reference samples per pixel")
    parser.add_argument("--out")
    parser.add_argument("--dominant", action="store_true", help="look the cube up along the dominant direction")
    parser.add_argument("--mirror", action="store_true", help="look the cube up along the mirror direction")
    parser.add_argument("--no-sun", action="store_true", help="the room probe's windows alone")
    parser.add_argument("--ibl", nargs="+", choices=IBL_SPECULAR_METHODS, default=["split_sum"],
                        help="environment specular method(s) to compare (default split_sum)")
    parser.add_argument("--ibl-samples", nargs="+", type=int, default=[32], metavar="N",
                        help="sample counts of the importance method (default 32)")
    parser.add_argument("--no-fresnel-weights", action="store_true",
                        help="importance: weight the samples by G2/G1 alone (F stays in the LUT factor)")
    parser.add_argument("--lod-bias", type=float, help="importance: the mip bias (default lighting.IMPORTANCE_LOD_BIAS)")
    parser.add_argument("--no-point-light", action="store_true", help="skip the point-light scene")
    parser.add_argument("--sun-extract", action="store_true",
                        help="the whole probe against its sun extracted as a directional light (docs/ibl.md)")
    parser.add_argument("--probe", choices=("room", "sky"), default="room", help="with --sun-extract: which probe")
    parser.add_argument("--spheres", choices=("grid", "issue18"), default="grid",
                        help="the grid (metallic × roughness, base colour 0.8) or issue 18's spheres")
    args = parser.parse_args(argv)
    from runtime.passes import lighting
    if args.dominant or args.mirror:
        lighting.DOMINANT_DIRECTION = not args.mirror
    if args.no_fresnel_weights:
        lighting.IMPORTANCE_FRESNEL_WEIGHTS = False
    if args.lod_bias is not None:
        lighting.IMPORTANCE_LOD_BIAS = args.lod_bias
    config = dict(SMALL if args.small else FULL)
    if args.samples:
        config["samples"] = args.samples
    if args.spheres == "issue18":
        config.update(ISSUE18_SPHERES)
    if args.sun_extract:
        run_sun(config, args.probe)
        return
    run(config, args.model, args.out, sun=not args.no_sun, ibl_specular=configurations(args.ibl, args.ibl_samples),
        point_light=not args.no_point_light)


if __name__ == "__main__":
    main()
