"""Hold the lighting against the Monte-Carlo reference: the full sphere grid (docs/runtime.md tables).

    .venv/bin/python -m scripts.pbr_reference            # full: 3 metallic × 8 roughness, 128² probe, 1024 spp
    .venv/bin/python -m scripts.pbr_reference --small    # what tests/test_pbr_reference.py runs
    .venv/bin/python -m scripts.pbr_reference --model v1 # against the BRDF before issue 10

Prints one markdown table per scene (environment, point light) and the summary
(mean over spheres, metals, dielectrics, N·V < 0.3). ``--out`` writes the beauty
and the reference as EXR for a look.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bake import ibl
from runtime.gl.context import create_context
from runtime.scene import Light
from tests.support import path_tracer as PT
from tests.support import path_tracer_scenes as S

FULL = dict(metallic=(0.0, 0.5, 1.0), roughness=(0.02, 0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0), cube=128,
            samples=1024, pixels=40, stride=1, lut=(128, 1024))
SMALL = dict(metallic=(0.0, 1.0), roughness=(0.05, 0.2, 0.5, 1.0), cube=64, samples=256, pixels=32, stride=2,
             lut=(64, 512))
LIGHT = Light("key", position=(3.0, 4.0, 8.0), color=(1.0, 0.95, 0.9), intensity=150.0, shadow="none")


def summary(rows) -> dict:
    metals = [r for r in rows if r.material.metallic == 1.0]
    diel = [r for r in rows if r.material.metallic == 0.0]
    low = [r.bands[S.NV_BANDS[0]] for r in rows if r.band_pixels[S.NV_BANDS[0]]]
    return dict(all=np.mean([r.mean for r in rows]), metal_max=max(r.mean for r in metals),
                metal=np.mean([r.mean for r in metals]), dielectric=np.mean([r.mean for r in diel]),
                noise=np.mean([r.noise for r in rows]), grazing=np.mean(low), grazing_max=max(low))


def run(config: dict, model: str = "v2", out=None, log=print, sun: bool = True):
    ctx = create_context()
    try:
        started = time.perf_counter()
        settings = ibl.IBLSettings(lut_size=config["lut"][0], lut_samples=config["lut"][1])
        environment = S.bake_room(config["cube"], settings, sun=sun)
        log(f"bake {config['cube']}² probe ({'windows and sun' if sun else 'windows'}), {len(environment.specular)} mips: "
            f"{time.perf_counter() - started:.1f} s")
        env = PT.Environment(environment.skybox[..., :3])
        results = {}
        for label, kwargs in (("environment", dict(environment=environment)),
                              ("point light", dict(environment=None, lights=[LIGHT]))):
            started = time.perf_counter()
            frame = S.sphere_grid_frame(ctx, metallic=config["metallic"], roughness=config["roughness"],
                                        pixels_per_sphere=config["pixels"], stride=config["stride"], **kwargs)
            ref, err = S.reference(frame, env if label == "environment" else None, config["samples"], model,
                                   lights=kwargs.get("lights", ()))
            rows = S.compare(frame, ref, err)
            results[label] = rows
            log(S.table(rows, f"\n{label} ({model} reference, {time.perf_counter() - started:.1f} s)"))
            s = summary(rows)
            log("summary: " + ", ".join(f"{k} {100 * v:.1f} %" for k, v in s.items()))
            if out is not None:
                from runtime.render import write_aov
                write_aov(out, "beauty", frame.image, stem=f"reference_{label.replace(' ', '_')}_runtime")
        return results
    finally:
        ctx.release()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--small", action="store_true")
    parser.add_argument("--model", default="v2", choices=("v1", "v2"))
    parser.add_argument("--samples", type=int)
    parser.add_argument("--out")
    parser.add_argument("--dominant", action="store_true", help="look the cube up along the dominant direction")
    parser.add_argument("--no-sun", action="store_true", help="the room probe's windows alone")
    args = parser.parse_args(argv)
    if args.dominant:
        from runtime.passes import lighting
        lighting.DOMINANT_DIRECTION = True
    config = dict(SMALL if args.small else FULL)
    if args.samples:
        config["samples"] = args.samples
    run(config, args.model, args.out, sun=not args.no_sun)


if __name__ == "__main__":
    main()
