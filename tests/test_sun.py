"""Sun extraction (``[environment] sun = "extract"``, bake/ibl/sun.py, docs/ibl.md "Sun extraction").

The rule against analytic probes whose sun is known (tests/support/path_tracer_scenes.py), the
energy bookkeeping (sun + remainder = original), the manifest key, the bake (the light, the maps,
the cache key, the warning, the inspect summary), and the main figure in small: the metal spheres
under the outdoor probe against the path tracer of the original, unsplit probe.
"""

from __future__ import annotations

import io

import numpy as np
import pytest

from bake import ibl, steps
from bake.ibl import sun as SN
from bake.manifest import ManifestError, load_manifest
from penumbra_core.ibl import face_directions, texel_solid_angles
from tests.support import path_tracer as PT
from tests.support import path_tracer_scenes as S
from tests.test_ibl import ENV_TOML, write_exr


def _angle(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def _totals(cube) -> np.ndarray:
    omega = texel_solid_angles(cube.shape[1])[None, :, :, None]
    return (np.asarray(cube, np.float64) * omega).sum(axis=(0, 1, 2))


def test_neighbours_are_mutual_across_face_edges():
    """Every texel is a neighbour of each of its four neighbours, and they are one texel away."""
    n = 8
    table = SN.texel_neighbours(n)
    d = face_directions(n).reshape(-1, 3)
    for k in range(4):
        assert all(i in table[j] for i, j in enumerate(table[:, k]))
    cos = np.einsum("pc,pkc->pk", d, d[table])
    assert np.degrees(np.arccos(cos.min())) < 1.5 * 90.0 / n


@pytest.fixture(scope="module")
def room128():
    cube = S.room_cube(128)
    return cube, SN.extract_sun(cube)


def test_extracted_sun_is_the_probes_sun(room128):
    """The room probe's sun (1.2° disc of radiance (3200, 2900, 2500) inside a window): its direction to
    0.1°, its radius to 3 %, its irradiance (the disc's radiance above the window's, times its solid angle)
    to 3 %."""
    _, found = room128
    sun = found.sun
    assert sun is not None, found.problem
    assert _angle(-sun.direction, S.SUN) < 0.1
    assert abs(sun.angular_radius - 1.2) < 0.03 * 1.2
    disc = 2 * np.pi * (1 - np.cos(np.radians(1.2)))
    window = np.array([38.0, 40.0, 44.0])
    expected = (np.array([3200.0, 2900.0, 2500.0]) - window) * disc
    np.testing.assert_allclose(sun.irradiance, expected, rtol=0.03)
    assert sun.color.max() == 1.0


def test_sun_plus_remainder_is_the_original(room128):
    """Energy: Σ L ω over the sphere and the irradiance on normals that see the whole sun (and one that sees
    none of it) agree within 0.5 % between the original and remainder + directional light."""
    cube, found = room128
    sun = found.sun
    np.testing.assert_allclose(_totals(found.remainder) + sun.irradiance, _totals(cube), rtol=5e-3)
    normals = np.array([S.SUN, [0, 1, 0], [1, 0, 0], [0, 0, 1], [0.3, -0.2, 0.9], -S.SUN], np.float64)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    original = SN.irradiance_on(cube, normals)
    split = SN.irradiance_on(found.remainder, normals) + SN.sun_irradiance_on(sun, normals)
    np.testing.assert_allclose(split, original, rtol=5e-3)
    # the sun is gone from the remainder: nothing in it is brighter than the windows
    assert found.remainder.max() < 50.0 < cube.max()


@pytest.mark.parametrize("case", ["windows", "overcast", "wide"])
def test_a_probe_without_a_compact_bright_region_has_no_sun(case):
    """The room's windows alone (21× the mean: no sun), a smooth overcast sky, a bright 15° disc (too wide)."""
    if case == "windows":
        cube = S.room_cube(32, sun=False)
    else:
        d = face_directions(32)
        cube = np.repeat((1.0 + 0.8 * np.maximum(d[..., 1:2], 0.0)), 3, axis=-1)
        if case == "wide":
            cube = np.where((d @ S.SUN > np.cos(np.radians(15.0)))[..., None], 500.0, cube)
    found = SN.extract_sun(cube.astype(np.float32))
    assert found.sun is None and found.remainder is not None
    np.testing.assert_array_equal(found.remainder, cube.astype(np.float32))
    assert ("spans more than" if case == "wide" else "the mean luminance") in found.problem


# ----------------------------------------------------------------------------- manifest

def _env_scene(folder, sun_line: str, lights: str = "", sky=None):
    (folder / "env").mkdir(parents=True)
    d = ibl.equirect_directions(128, 64)
    if sky is None:
        sky = S.sky_radiance(d)
    write_exr(folder / "env" / "sky.exr", sky, "float")
    (folder / "scene.toml").write_text('[scene]\nname = "sunny"\n' + ENV_TOML + sun_line + "\n" + lights)
    return folder


@pytest.mark.parametrize("line, method, radius", [
    ('sun = "extract"', "volume", 8.0),
    ('sun = { method = "map" }', "map", 8.0),
    ('sun = { method = "wedge", max_radius = 4 }', "wedge", 4.0),
])
def test_manifest_sun_key(tmp_path, line, method, radius):
    manifest = load_manifest(_env_scene(tmp_path, line))
    assert (manifest.environment.sun.method, manifest.environment.sun.max_radius) == (method, radius)
    assert manifest.environment.sun.max_radius == radius


def test_manifest_default_matches_the_extraction_default(tmp_path):
    from bake.manifest import SunSpec

    assert SunSpec().max_radius == SN.DEFAULT_MAX_RADIUS == ibl.IBLSettings().sun_max_radius
    assert load_manifest(_env_scene(tmp_path, 'sun = "none"')).environment.sun is None


@pytest.mark.parametrize("line, lights, message", [
    ('sun = "find"', "", 'environment.sun: must be "extract", "none" or a table'),
    ('sun = { method = "laser" }', "", "environment.sun.method: must be one of volume"),
    ('sun = { max_radius = 20 }', "", "environment.sun.max_radius: must be ≤ 10"),
    ('sun = { methd = "map" }', "", "environment.sun: unknown key 'methd'"),
    ('sun = "extract"', '[[lights]]\nname = "sun"\nposition = [0, 3, 0]\n', "lights[0].name: 'sun' is the light"),
])
def test_manifest_sun_errors_name_the_field(tmp_path, line, lights, message):
    with pytest.raises(ManifestError) as info:
        load_manifest(_env_scene(tmp_path, line, lights))
    text = str(info.value)
    assert "\n" not in text and message in text, text


def test_sun_setting_is_in_the_environment_cache_key(tmp_path):
    manifest = load_manifest(_env_scene(tmp_path / "a", 'sun = "extract"'))
    other = load_manifest(_env_scene(tmp_path / "b", 'sun = { max_radius = 5 }'))
    plain = load_manifest(_env_scene(tmp_path / "c", ""))
    keys = {steps.ibl_settings(m.environment).as_dict()["sun"] + str(steps.ibl_settings(m.environment).sun_max_radius)
            for m in (manifest, other, plain)}
    assert len(keys) == 3


# ----------------------------------------------------------------------------- the bake

@pytest.fixture(scope="module")
def sun_bake(tmp_path_factory):
    from bake.pipeline import Progress, bake

    source = _env_scene(tmp_path_factory.mktemp("sun") / "src", 'sun = { method = "none" }')
    stream = io.StringIO()
    report = bake(source, tmp_path_factory.mktemp("sun_out"), progress=Progress(stream=stream))
    return report, stream.getvalue()


def test_bake_writes_the_sun_light_and_the_remainders_maps(sun_bake):
    from runtime.pack import open_pack
    from runtime.pack_summary import format_summary, summarize
    from runtime.scene import load_scene

    report, log = sun_bake
    assert not report.warnings
    with open_pack(report.pack) as pack:
        scene = load_scene(pack)
        (light,) = [light for light in scene.lights if light.name == "sun"]
        assert light.type == "directional" and light.shadow == "none"
        assert _angle(-np.asarray(light.direction), S.SKY_SUN) < 1.0
        assert 0.0 < light.angular_radius < 3.0
        env = scene.environment
        skybox = env.skybox[..., :3].astype(np.float64)
        mirror = env.specular[0][..., :3].astype(np.float64)
        # the skybox keeps the sun, the maps do not; the light carries what they lost
        assert skybox.max() > 1e4 > 10 * mirror.max()
        lost = _totals(skybox) - _totals(mirror)
        # (scaled as the runtime scales the maps: by the environment's intensity)
        np.testing.assert_allclose(np.asarray(light.color) * light.intensity, lost * env.intensity, rtol=5e-3)
        text = format_summary(summarize(pack))
    assert "sun:     extracted: direction (" in text and "angular radius" in text and "intensity" in text


def test_bake_warns_when_it_finds_no_sun(tmp_path):
    from bake.pipeline import Progress, bake

    source = _env_scene(tmp_path / "src", 'sun = "extract"', sky=S.sky_radiance(ibl.equirect_directions(128, 64), sun=False))
    stream = io.StringIO()
    report = bake(source, tmp_path / "out", progress=Progress(stream=stream))
    assert len(report.warnings) == 1 and "no compact bright region" in report.warnings[0]
    assert "warning: " in stream.getvalue() and "environment.map" in report.warnings[0]
    from runtime.pack import open_pack
    from runtime.scene import load_scene

    with open_pack(report.pack) as pack:
        scene = load_scene(pack)
        assert not scene.lights and pack.json("scene")["environment"]["sun"] is None
        assert np.array_equal(scene.environment.specular[0], scene.environment.skybox)


# ----------------------------------------------------------------------------- the spheres against the path tracer

#: The metals under the outdoor probe (sky + a 0.8° sun, 64² cube, 256 reference samples, every other pixel):
#: the split sum of the whole probe against the sun extracted and lit as a directional light. Measured
#: (roughness 0.2, 0.5, 0.75): 7.5, 17.8, 15.8 % → 4.0, 5.0, 4.3 % (the full table: docs/ibl.md).
SUN_TARGET = 0.055


def test_extracted_sun_brings_the_metals_to_the_path_tracer(gl_context):
    settings = ibl.IBLSettings(lut_size=64, lut_samples=256, base_samples=128, max_samples=512)
    cube = S.room_cube(64, radiance=S.sky_radiance)
    before = S.bake_cube(cube, settings)
    after, light = S.bake_room_extracted(64, settings, radiance=S.sky_radiance)
    grid = dict(metallic=(1.0,), roughness=(0.2, 0.5, 0.75), pixels_per_sphere=32, stride=2)
    frame_before = S.sphere_grid_frame(gl_context, before, **grid)
    frame_after = S.sphere_grid_frame(gl_context, after, lights=[light], **grid)
    assert np.array_equal(frame_before.n, frame_after.n)
    ref, err = S.reference(frame_before, PT.Environment(cube), samples=512)  # the original, unsplit probe
    rows_before, rows_after = S.compare(frame_before, ref, err), S.compare(frame_after, ref, err)
    print("\n" + S.table(rows_before, "[sun] outdoor probe, split sum of the whole probe"))
    print(S.table(rows_after, "[sun] outdoor probe, sun extracted (directional light) + split sum of the rest"))
    for b, a in zip(rows_before, rows_after):
        assert a.noise < 0.05
        assert a.mean <= SUN_TARGET, (a.material, a.mean)
        assert a.mean < 0.7 * b.mean, (a.material, b.mean, a.mean)


def test_a_sun_on_a_dim_sky_leaves_no_bright_spot_in_the_remainder():
    """A limb-darkened sun whose edge fades over three texels (the demo's sky, drawn antialiased in its
    lat-long and resampled to the cube) on a dim sky: its edge texels lie below the region's threshold yet
    far above the sky. The region grows ring by ring
    until the sun has faded into the sky, so the remainder keeps nothing brighter than a few times the sky
    there (a mirror would show what is left as a second, dimmer sun), and the energy still adds up."""
    n = 128
    d = face_directions(n)
    toward = np.array([0.6, 0.5, -0.6]) / np.linalg.norm([0.6, 0.5, -0.6])
    angle = np.degrees(np.arccos(np.clip(d @ toward, -1.0, 1.0)))
    radius, texel = 0.75, 90.0 / n
    coverage = np.clip((radius - angle) / (3.0 * texel) + 0.5, 0.0, 1.0)
    mu = np.sqrt(np.clip(1.0 - (angle / radius) ** 2, 0.0, 1.0))
    sky = 0.3
    cube = (sky + 4.0e4 * (0.4 + 0.6 * mu) * coverage)[..., None] * np.array([1.0, 0.92, 0.8])
    found = SN.extract_sun(cube.astype(np.float32))
    assert found.sun is not None, found.problem
    near = angle < 5.0
    assert found.remainder[near].max() < 4.0 * sky, found.remainder[near].max()
    np.testing.assert_allclose(_totals(found.remainder) + found.sun.irradiance, _totals(cube), rtol=5e-3)
    assert _angle(-found.sun.direction, toward) < 0.1
