"""The whole frame as users run it: the demo pack against ray tracing, the render
and demo commands, several lights, errors, and no leaks."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import OpenImageIO as oiio
import pytest
import trimesh

from runtime.pack import open_pack
from runtime.renderer import Renderer
from runtime.scene import Light, load_scene
from tests.support import raytrace
from tests.support import sv_scenes as S
from tests.conftest import REPO
from tests.support.leaks import live_gl_objects, rss_mb

SIZE = (256, 144)


def _render(ctx, scene, shadows, view=None, casters="lod", size=SIZE):
    renderer = Renderer(ctx, scene, size, shadows=shadows, casters=casters)
    try:
        renderer.render(renderer.camera(view))
        out = {name: renderer.aov(name) for name in renderer.aov_names()}
        out["bias"] = {name: getattr(p, "bias", None) for name, p in renderer.shadow_passes.items()}
        return out
    finally:
        renderer.release()


def _report(label, by_bias, physical):
    print(f"\n[{label}] covered={by_bias['covered']} "
          f"by-bias: {by_bias['mismatches']} px ({by_bias['mismatch_fraction']:.3%}), "
          f"far={by_bias['mismatches_far_from_boundary']}; "
          f"physical: {physical['mismatches']} px ({physical['mismatch_fraction']:.3%}), "
          f"far={physical['mismatches_far_from_boundary']}, slab={physical['ignored']}")


VIEWS = ("main", "sculpture", "curtain", "door", "reflections")


@pytest.mark.parametrize("view", VIEWS)
def test_demo_volumes_match_ray_tracing(gl_context, demo_scene, view):
    out = _render(gl_context, demo_scene, {"key": "volume", "lamp": "none"}, view)
    key = demo_scene.light("key")
    by_bias, physical = raytrace.hard_shadow_figures(out["position"], out["visibility:key"], demo_scene.casters,
                                                     key.position, out["bias"]["key"])
    _report(f"volume {view}", by_bias, physical)
    assert by_bias["covered"] > 0.5 * SIZE[0] * SIZE[1]
    for figures in (by_bias, physical):
        assert figures["mismatches_far_from_boundary"] == 0
        assert figures["mismatch_fraction"] <= 0.005


@pytest.mark.parametrize("view", VIEWS)
def test_demo_shadow_map_baseline_is_measured(gl_context, demo_scene, view):
    """No threshold beyond "it runs and is a shadow": the figures show what volumes gain."""
    volume = _render(gl_context, demo_scene, {"key": "volume", "lamp": "none"}, view)
    mapped = _render(gl_context, demo_scene, {"key": "map", "lamp": "none"}, view)
    key = demo_scene.light("key")
    bias = volume["bias"]["key"]
    for label, out in (("volume", volume), ("map", mapped)):
        by_bias, physical = raytrace.hard_shadow_figures(out["position"], out["visibility:key"],
                                                         demo_scene.casters, key.position, bias)
        _report(f"{label} {view}", by_bias, physical)
    assert physical["mismatch_fraction"] < 0.10
    np.testing.assert_array_equal(mapped["position"], volume["position"])


def test_lod_casters_against_full_resolution_ray_tracing(gl_context, demo_scene):
    """The LOD trade-off: LOD-caster shadows measured against the full casters' ray-traced shadows."""
    key = demo_scene.light("key")
    figures = {}
    for casters in ("lod", "full"):
        out = _render(gl_context, demo_scene, {"key": "volume", "lamp": "none"}, "sculpture", casters=casters)
        figures[casters] = raytrace.hard_shadow_figures(out["position"], out["visibility:key"],
                                                        demo_scene.full_casters, key.position, out["bias"]["key"])
        _report(f"{casters} casters vs full-caster rays", *figures[casters])
    # Full casters meet the hard-shadow criterion against their own rays...
    assert figures["full"][1]["mismatches_far_from_boundary"] == 0
    assert figures["full"][1]["mismatch_fraction"] <= 0.005
    # ...and the LOD stays close: its error is confined to a thin band along the outline.
    assert figures["lod"][1]["mismatch_fraction"] <= 0.02


def test_position_aov_is_exact_enough_to_ray_trace_from(gl_context, demo_scene):
    out = _render(gl_context, demo_scene, {"key": "none", "lamp": "none"}, "main")
    from runtime.camera import Camera

    camera = Camera.from_view(demo_scene.view("main"), SIZE)
    meshes = [trimesh.Trimesh(np.asarray(m.positions, np.float64), np.asarray(m.indices, np.int64), process=False)
              for m in demo_scene.meshes]
    world = trimesh.util.concatenate(meshes)
    directions = camera.pixel_rays().reshape(-1, 3)
    origins = np.repeat(camera.eye[None, :], len(directions), axis=0)
    hits, rays, _ = world.ray.intersects_location(origins, directions, multiple_hits=False)
    distance = np.full(len(directions), np.inf)
    distance[rays] = np.linalg.norm(hits - camera.eye, axis=1)
    position = out["position"].reshape(-1, 4)
    covered = position[:, 3] > 0.5
    rendered = np.linalg.norm(position[:, :3] - camera.eye, axis=1)
    # Leave out depth discontinuities, where a pixel centre may see either surface.
    grid = np.where(np.isfinite(distance), distance, 1e6).reshape(SIZE[1], SIZE[0])
    jump = np.zeros(grid.shape, bool)
    for axis in (0, 1):
        step = np.abs(np.diff(grid, axis=axis)) > 0.02 * np.minimum(np.delete(grid, 0, axis), np.delete(grid, -1, axis))
        jump |= np.pad(step, [(1, 0) if a == axis else (0, 0) for a in (0, 1)])
        jump |= np.pad(step, [(0, 1) if a == axis else (0, 0) for a in (0, 1)])
    both = covered & np.isfinite(distance) & ~jump.reshape(-1)
    assert both.sum() > 0.8 * covered.sum()
    relative = np.abs(rendered[both] - distance[both]) / distance[both]
    assert np.median(relative) < 1e-5 and np.percentile(relative, 99) < 1e-3


def _two_light_scene():
    scene = S.build_scene({"knot": S.torus_knot(center=(0.6, 1.4, 0.0)), "hull": S.random_hull(3, (-1.0, 1.0, -0.4))},
                          (1.5, 4.0, 1.0), (2.8, 3.2, 4.0), (0.0, 0.5, 0.0))
    scene.lights = [Light("key", position=(1.5, 4.0, 1.0), shadow="volume"),
                    Light("fill", position=(-2.0, 3.0, 2.0), shadow="map", intensity=20.0)]
    return scene


def test_two_lights_each_with_its_own_method_have_independent_masks(gl_context):
    scene = _two_light_scene()
    both = _render(gl_context, scene, {})
    key_alone = _render(gl_context, scene, {"fill": "none"})
    fill_alone = _render(gl_context, scene, {"key": "none"})
    np.testing.assert_array_equal(both["visibility:key"], key_alone["visibility:key"])
    np.testing.assert_array_equal(both["visibility:fill"], fill_alone["visibility:fill"])
    assert not np.array_equal(both["visibility:key"], both["visibility:fill"])
    bias = both["bias"]["key"]
    for name, limit in (("key", 0.005), ("fill", 0.05)):
        light = scene.light(name)
        by_bias, physical = raytrace.hard_shadow_figures(both["position"], both[f"visibility:{name}"],
                                                         scene.casters, light.position, bias)
        _report(f"two lights: {name} ({light.shadow})", by_bias, physical)
        assert physical["mismatch_fraction"] <= limit
    # The beauty sees both: where only the fill is blocked it is darker than fully lit, lighter than both blocked.
    lum = both["beauty"][..., :3].sum(axis=2)
    covered = both["position"][..., 3] > 0.5
    only_fill = covered & (both["visibility:key"] > 0.5) & (both["visibility:fill"] < 0.5)
    neither = covered & (both["visibility:key"] < 0.5) & (both["visibility:fill"] < 0.5)
    assert only_fill.sum() > 50 and neither.sum() > 50
    assert np.median(lum[only_fill]) > np.median(lum[neither])


def test_200_frames_leave_gl_objects_and_memory_flat(gl_context):
    scene = _two_light_scene()
    baseline = live_gl_objects()
    renderer = Renderer(gl_context, scene, (64, 36))
    try:
        camera = renderer.camera()
        for _ in range(20):
            renderer.render(camera)
        gl_context.finish()
        objects, rss = live_gl_objects(), rss_mb()
        for _ in range(200):
            renderer.render(camera)
        gl_context.finish()
        assert live_gl_objects() == objects
        assert rss_mb() - rss < 8.0
    finally:
        renderer.release()
    assert live_gl_objects() == baseline


def penumbra(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bake", *map(str, args)], capture_output=True, text=True,
                          cwd=REPO, timeout=600)


def _read_exr(path) -> dict[str, np.ndarray]:
    """Channel name → (H, W) float32, read with OpenImageIO (independent of our writer)."""
    image = oiio.ImageInput.open(str(path))
    assert image is not None, oiio.geterror()
    try:
        names, pixels = list(image.spec().channelnames), image.read_image(format="float")
    finally:
        image.close()
    return {name: pixels[:, :, k] for k, name in enumerate(names)}


def test_render_command_writes_every_aov(demo_pack, tmp_path):
    out = tmp_path / "frame"
    result = penumbra("render", demo_pack, "--view", "main", "--size", "128x72", "--out", out,
                      "--aov", "beauty", "ldr", "position", "normal", "depth", "--aov", "albedo", "material",
                      "mask:key", "visibility:key", "visibility:lamp", "--shadow", "key=map", "lamp=volume")
    assert result.returncode == 0, result.stderr
    expected = ["albedo.exr", "beauty.exr", "depth.exr", "ldr.png", "mask_key.exr", "material.exr", "normal.exr",
                "position.exr", "visibility_key.exr", "visibility_lamp.exr"]
    assert sorted(p.name for p in out.iterdir()) == expected
    position = _read_exr(out / "position.exr")
    assert sorted(position) == ["A", "B", "G", "R"] and position["R"].shape == (72, 128)
    covered = position["A"] > 0.5
    depth = _read_exr(out / "depth.exr")["Z"]
    from runtime.camera import Camera

    with open_pack(demo_pack) as pack:
        camera = Camera.from_view(load_scene(pack).view("main"), (128, 72))
    xyz = np.stack([position[c] for c in "RGB"], axis=-1).astype(np.float64)
    expected_depth = -(xyz @ camera.view[2, :3].astype(np.float64) + camera.view[2, 3])
    assert np.isinf(depth[~covered]).all()
    np.testing.assert_allclose(depth[covered], expected_depth[covered], rtol=1e-5)
    visibility = _read_exr(out / "visibility_key.exr")["Y"]
    assert visibility.min() >= 0.0 and visibility.max() <= 1.0
    assert (visibility[covered] < 0.5).mean() > 0.01 and (visibility[covered] > 0.5).mean() > 0.5


def test_render_explicit_camera(demo_pack, tmp_path):
    result = penumbra("render", demo_pack, "--eye", "0,1.6,2.5", "--target", "0,0.8,-1", "--fov", "60",
                      "--size", "64x36", "--aov", "depth", "--out", tmp_path)
    assert result.returncode == 0, result.stderr
    depth = _read_exr(tmp_path / "depth.exr")["Z"]
    assert depth.shape == (36, 64) and np.all(depth > 0.0)


@pytest.mark.parametrize("args, expected", [
    (["--shadow", "moon=map"], "--shadow moon=map: no light named 'moon' (lights: key, lamp, spot, sun)"),
    (["--shadow", "key=raytraced"], "--shadow key=raytraced: unknown method 'raytraced'"),
    (["--aov", "visibility:moon"], "--aov visibility:moon: unknown AOV"),
    (["--view", "attic"], "--view attic: no such view"),
    (["--ssr-frames", "0"], "--ssr-frames: expected a whole number ≥ 1"),
])
def test_render_errors_are_one_line(demo_pack, tmp_path, args, expected):
    result = penumbra("render", demo_pack, "--size", "32x18", "--out", tmp_path / "x", *args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"penumbra: error: {expected}")
    assert not (tmp_path / "x").exists()


def test_render_still_averages_frames_of_moved_lobe_samples(gl_context, demo_scene):
    """``render_still`` (``penumbra render --ssr-frames N``): the composite's ``beauty`` and ``reflection`` are the
    mean of N frames whose lobe samples the SSR pass moved by runtime.passes.ssr.still's shifts, every pixel
    traced anew in each, and the passes after the composite (bloom, tonemap) read that mean; one frame is
    :meth:`render` bit for bit."""
    from runtime.passes.ssr.still import sample_shifts

    frames = 3
    renderer = Renderer(gl_context, demo_scene, (128, 72))
    try:
        camera = renderer.camera("main")
        renderer.render(camera)
        single = {name: renderer.aov(name) for name in ("reflection", "beauty", "ldr")}
        renderer.render_still(camera, 1)
        for name, image in single.items():
            np.testing.assert_array_equal(renderer.aov(name), image)
        ssr = renderer.pass_named("ssr")
        shifted = []
        for shift in sample_shifts(frames):
            ssr.sample_shift = shift
            ssr.reset_history()
            renderer.render(camera)
            shifted.append({name: renderer.aov(name).astype(np.float64) for name in ("reflection", "beauty")})
        ssr.sample_shift = (0.0, 0.0)
        assert sample_shifts(frames)[0] == (0.0, 0.0)
        assert np.abs(shifted[1]["reflection"] - shifted[0]["reflection"]).max() > 1e-3  # the shift moves samples
        renderer.render_still(camera, frames)
        for name in ("reflection", "beauty"):
            mean = sum(frame[name] for frame in shifted) / frames
            np.testing.assert_allclose(renderer.aov(name), mean, rtol=1e-5, atol=1e-6)
        assert not np.array_equal(renderer.aov("ldr"), single["ldr"])
        renderer.render(camera)  # the next frame is one frame again: shift and history back
        np.testing.assert_array_equal(renderer.aov("reflection"), single["reflection"])
    finally:
        renderer.release()


def test_render_converges_while_the_camera_stands_still(gl_context, demo_scene):
    """``Renderer(still_frames=N)`` (the window's ``--ssr-frames``): a frame that moved is the one frame a plain
    renderer draws; each frame at the same camera adds one frame of moved lobe samples, so that after N + 1
    frames the image is ``render_still(camera, N)``'s; a converged frame runs no SSR step and shows the same image
    (the particles are not added twice); a moved light, or a moved camera, starts again."""
    import dataclasses

    from runtime.renderer import PassTimer

    frames, size, names = 3, (128, 72), ("reflection", "beauty", "ldr")
    plain = Renderer(gl_context, demo_scene, size)
    converging = Renderer(gl_context, demo_scene, size, still_frames=frames)
    try:
        camera, other = plain.camera("main"), plain.camera("door")

        def images(renderer):
            return {name: renderer.aov(name) for name in names}

        def assert_same(a, b):
            for name in names:
                np.testing.assert_array_equal(a[name], b[name], err_msg=name)

        plain.render(camera)
        one = images(plain)
        plain.render_still(camera, frames)
        still = images(plain)
        converging.render(camera)
        assert_same(images(converging), one)
        assert converging.still_progress == (1, frames)
        for k in range(1, frames + 1):
            converging.render(camera)
            assert converging.still_progress == (k, frames)
        assert_same(images(converging), still)
        timer = PassTimer(gl_context, "wall")
        converging.render(camera, timer)  # converged: the mean again, no SSR step
        assert_same(images(converging), still)
        assert "ssr:converged" in timer.times and not any(name.startswith("ssr:trace") for name in timer.times)
        plain.render(other)
        converging.render(other)
        assert_same(images(converging), images(plain))
        assert converging.still_progress == (1, frames)
        for _ in range(3):  # moved back, then the still image's first two frames (the second's samples moved)
            converging.render(camera)
        converging.render_still(camera, 1)  # one frame from unmoved samples, whatever the window moved
        assert_same(images(converging), one)
        converging.render(other)
        converging.render(other)
        light = demo_scene.lights[0]
        converging.set_light(dataclasses.replace(light, position=tuple(np.add(light.position, (0.0, 0.1, 0.0)))))
        converging.render(other)
        assert converging.still_progress == (1, frames)
    finally:
        plain.release()
        converging.release()


def test_render_of_a_corrupt_pack_is_one_line(demo_pack, tmp_path):
    data = bytearray(demo_pack.read_bytes())
    data[len(data) // 2] ^= 0xFF
    bad = tmp_path / "bad.pack"
    bad.write_bytes(bytes(data))
    result = penumbra("render", bad, "--out", tmp_path / "x")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "corrupted" in lines[0]


def test_old_driver_is_one_line_and_nonzero(demo_pack, tmp_path, simulate_gl33, capsys):
    """A driver offering only GL 3.3 (simulated): the command says so and exits 2."""
    from penumbra_cli import main

    assert main(["render", str(demo_pack), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("penumbra: error: OpenGL 4.5 core is required")


def test_demo_command_writes_views_and_orbit(demo_pack, tmp_path):
    result = penumbra("demo", demo_pack, "--headless", "--out", tmp_path / "demo", "--size", "96x54", "--frames", "3")
    assert result.returncode == 0, result.stderr
    names = sorted(p.name for p in (tmp_path / "demo").iterdir())
    assert names == sorted([f"view_{v}.png" for v in VIEWS] + [f"orbit_{k:03d}.png" for k in range(3)])
    assert f"{len(VIEWS) + 3} frames in {tmp_path / 'demo'}" in result.stdout
    assert "not implemented yet" not in result.stderr  # the demo's lamp is drawn with its own method, soft


def test_demo_takes_the_environment_specular_options(demo_pack, tmp_path):
    """``penumbra demo --ibl-specular importance`` renders its frames with the importance-sampled
    specular (the window's G key): the main view differs from the split sum's."""
    views = {}
    for label, extra in (("split", []), ("importance", ["--ibl-specular", "importance", "--ibl-samples", "8"])):
        result = penumbra("demo", demo_pack, "--headless", "--out", tmp_path / label, "--size", "64x36",
                          "--frames", "1", *extra)
        assert result.returncode == 0, result.stderr
        views[label] = _png(tmp_path / label / "view_main.png")
    assert not np.array_equal(views["split"], views["importance"])


# ----------------------------------------------------------------------------- the overlay's settings as options
# `penumbra render` / `penumbra demo --headless` take what the window's overlay sets (issue 11).

SETTINGS = ["--light", "key=-1.5,2.5,1", "--light-intensity", "lamp=20", "--light-radius", "lamp=0.3",
            "--ibl", "off", "--bloom", "off", "--exposure", "1.5"]


def _png(path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"))


def test_render_settings_options_match_a_renderer_with_those_settings(demo_pack, tmp_path, gl_context):
    """--light (a negative coordinate), --light-intensity, --light-radius, --ibl, --bloom, --exposure
    give the frame of a Renderer built in-process with the same settings."""
    from runtime.demo_controls import edit_lights

    out = tmp_path / "set"
    result = penumbra("render", demo_pack, "--view", "main", "--size", "96x54", "--out", out, *SETTINGS,
                      "--aov", "beauty", "ldr", "visibility:key", "visibility:lamp")
    assert result.returncode == 0, result.stderr
    with open_pack(demo_pack) as pack:
        scene = edit_lights(load_scene(pack), positions={"key": (-1.5, 2.5, 1.0)}, intensities={"lamp": 20.0},
                            radii={"lamp": 0.3})
    assert scene.light("key").position == (-1.5, 2.5, 1.0) and scene.light("lamp").radius == 0.3
    renderer = Renderer(gl_context, scene, (96, 54), ibl=False, bloom=0.0, exposure=1.5)
    try:
        renderer.render(renderer.camera("main"))
        for name, channel in (("visibility:key", "Y"), ("visibility:lamp", "Y")):
            np.testing.assert_array_equal(_read_exr(out / f"{name.replace(':', '_')}.exr")[channel],
                                          renderer.aov(name))
        beauty = _read_exr(out / "beauty.exr")
        np.testing.assert_array_equal(np.stack([beauty[c] for c in "RGB"], -1), renderer.aov("beauty")[:, :, :3])
        from runtime.render import write_aov

        expected = write_aov(tmp_path, "ldr", renderer.aov("ldr"))
        np.testing.assert_array_equal(_png(out / "ldr.png"), _png(expected))
    finally:
        renderer.release()


@pytest.mark.parametrize("option, aov", [
    (["--light", "key=-1.5,2.5,1"], "visibility:key"),
    (["--light-intensity", "key=5"], "beauty"),
    (["--light-radius", "lamp=0.05"], "visibility:lamp"),
    (["--ibl", "off"], "beauty"),
    (["--bloom", "off"], "ldr"),
    (["--exposure", "2"], "ldr"),
    (["--ibl-specular", "importance", "--ibl-samples", "8"], "env_specular"),
])
def test_each_settings_option_changes_its_aov(demo_pack, tmp_path, option, aov):
    frames = {}
    for label, extra in (("default", []), ("set", option)):
        out = tmp_path / label
        result = penumbra("render", demo_pack, "--view", "main", "--size", "64x36", "--out", out, "--aov", aov,
                          *extra)
        assert result.returncode == 0, result.stderr
        path = next(out.iterdir())
        frames[label] = _png(path) if path.suffix == ".png" else np.stack(list(_read_exr(path).values()), -1)
    assert not np.array_equal(frames["default"], frames["set"])


@pytest.mark.parametrize("args, expected", [
    (["--light", "moon=0,1,0"], "--light moon=0,1,0: no light named 'moon' (lights: key, lamp, spot, sun)"),
    (["--light", "sun=0,1,0"], "--light sun=0,1,0: 'sun' is a directional light, which has no position"),
    (["--light", "key=1,2"], "--light: key=: expected X,Y,Z"),
    (["--light", "key"], "--light: expected NAME=X,Y,Z"),
    (["--light-intensity", "key=-3"], "--light-intensity: key=-3: an intensity must be"),
    (["--light-intensity", "key=bright"], "--light-intensity: expected NAME=an intensity"),
    (["--light-intensity", "moon=3"], "--light-intensity moon=3: no light named 'moon'"),
    (["--light-radius", "lamp=0"], "--light-radius lamp=0: a sphere light needs radius > 0"),
    (["--ibl", "maybe"], "--ibl: expected on or off, got 'maybe'"),
    (["--bloom", "1"], "--bloom: expected on or off, got '1'"),
    (["--exposure", "-1"], "--exposure: a positive exposure"),
])
def test_settings_option_errors_are_one_line(demo_pack, tmp_path, args, expected):
    for command in (["render", demo_pack, "--out", tmp_path / "x"], ["demo", demo_pack, "--headless", "--out",
                                                                     tmp_path / "x", "--frames", "1"]):
        result = penumbra(*command, "--size", "32x18", *args)
        assert result.returncode == 2, result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"penumbra: error: {expected}"), lines
        assert not (tmp_path / "x").exists()


def test_headless_demo_takes_the_settings_options(demo_pack, tmp_path):
    """The headless demo's view frames are the render command's ldr with the same options, and quiet
    (no progress bar) when stderr is not a terminal."""
    demo = penumbra("demo", demo_pack, "--headless", "--out", tmp_path / "demo", "--size", "64x36", "--frames", "1",
                    "--shadow", "key=map", *SETTINGS)
    assert demo.returncode == 0, demo.stderr
    assert "demo:" not in demo.stderr and "frame/s" not in demo.stderr and "%" not in demo.stderr
    render = penumbra("render", demo_pack, "--view", "main", "--size", "64x36", "--out", tmp_path / "r",
                      "--aov", "ldr", "--shadow", "key=map", *SETTINGS)
    assert render.returncode == 0, render.stderr
    np.testing.assert_array_equal(_png(tmp_path / "demo" / "view_main.png"), _png(tmp_path / "r" / "ldr.png"))
