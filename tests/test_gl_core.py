"""Runtime GL core: context checks, shader loading, camera conventions, stencil helper, leaks."""

from __future__ import annotations

import os

import moderngl
import numpy as np
import pytest

from runtime.errors import PenumbraError
from runtime.gl.context import REQUIRED_LIMITS, DriverInfo, check_driver
from tests.support import sv_scenes as S
from tests.support.leaks import live_gl_objects, rss_mb


# -- context ---------------------------------------------------------------------------------

def _good_limits():
    return {name: minimum for name, (minimum, _) in REQUIRED_LIMITS.items()}


def test_old_driver_gives_one_clear_error():
    old = DriverInfo((3, 3), "llvmpipe (LLVM 12.0.0, 256 bits)", "3.3 (Core Profile) Mesa 21.0.3", limits=_good_limits())
    with pytest.raises(PenumbraError) as info:
        check_driver(old)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("OpenGL 4.5 core is required; the driver offers 3.3 (llvmpipe")


def test_missing_features_are_named():
    limits = _good_limits()
    limits["GL_MAX_FRAGMENT_SHADER_STORAGE_BLOCKS"] = 0
    with pytest.raises(PenumbraError, match="GL_MAX_FRAGMENT_SHADER_STORAGE_BLOCKS is 0"):
        check_driver(DriverInfo((4, 5), "Some GPU", limits=limits))
    with pytest.raises(PenumbraError, match="core profile"):
        check_driver(DriverInfo((4, 6), "Some GPU", profile_mask=2, limits=_good_limits()))
    check_driver(DriverInfo((4, 6), "Some GPU", limits=_good_limits()))  # enough: no error


def test_create_context_reports_what_an_old_driver_offers(simulate_gl33):
    """moderngl refusing 4.5 turns into the same one-line error, naming the offered version."""
    from runtime.gl import context as context_module

    with pytest.raises(PenumbraError, match=r"^OpenGL 4\.5 core is required; the driver offers 3\.3 \(llvmpipe"):
        context_module.create_context()


def test_real_context_passes_the_check(ctx):
    info = DriverInfo.from_context(ctx)
    check_driver(info)
    assert info.version >= (4, 5)
    print(f"\n[driver] {info.renderer} / {info.version_string}")


def test_pyopengl_uses_the_egl_platform():
    import runtime.gl.stencil  # noqa: F401

    assert os.environ.get("PYOPENGL_PLATFORM") == "egl"


# -- shaders -------------------------------------------------------------------------------

def _write(dirpath, name, text):
    p = dirpath / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)
    return p


FRAG = "#version 450 core\nout vec4 c;\nvoid main() { c = vec4(1.0); }\n"


def test_compile_error_in_include_names_its_file_and_line(ctx, tmp_path):
    from runtime.shaderlib import ShaderError, load_program

    _write(tmp_path, "lib/helpers.glsl", "// helpers\n\nfloat helper(float x)\n{\n    return x * not_declared;\n}\n")
    _write(tmp_path, "a.vert", '#version 450 core\n#include "lib/helpers.glsl"\nin vec3 p;\n'
           "void main() { gl_Position = vec4(p * helper(1.0), 1.0); }\n")
    _write(tmp_path, "a.frag", FRAG)
    with pytest.raises(ShaderError) as info:
        load_program(ctx, "a.vert", "a.frag", root=tmp_path)
    err = info.value
    assert "\n" not in str(err)
    assert err.file.endswith("helpers.glsl") and err.line == 5, str(err)
    assert "not_declared" in str(err)


def test_compile_error_after_an_include_maps_back_to_the_stage_file(ctx, tmp_path):
    from runtime.shaderlib import ShaderError, load_program

    _write(tmp_path, "inc.glsl", "const float K = 2.0;\nconst float L = 3.0;\nconst float M = 4.0;\n")
    _write(tmp_path, "b.frag", '#version 450 core\n#include "inc.glsl"\n#include "inc.glsl"\nout vec4 c;\n'
           "void main()\n{\n    c = vec4(K)\n}\n")  # missing ';' -> error reported at line 8
    _write(tmp_path, "b.vert", "#version 450 core\nvoid main() { gl_Position = vec4(0.0); }\n")
    with pytest.raises(ShaderError) as info:
        load_program(ctx, "b.vert", "b.frag", root=tmp_path)
    err = info.value
    assert err.file.endswith("b.frag") and err.line == 8, str(err)
    assert str(err).startswith("shader compile error: ") and "b.frag:8:" in str(err)


def test_version_must_come_first_and_includes_must_exist(tmp_path):
    from runtime.shaderlib import ShaderError, preprocess

    _write(tmp_path, "late.vert", "// comment\n#version 450 core\nvoid main() {}\n")
    with pytest.raises(ShaderError, match="#version must come first"):
        preprocess("late.vert", tmp_path)
    _write(tmp_path, "missing.vert", '#version 450 core\n#include "nope.glsl"\nvoid main() {}\n')
    with pytest.raises(ShaderError, match='#include "nope.glsl" not found'):
        preprocess("missing.vert", tmp_path)


def test_link_error_is_one_line(ctx, tmp_path):
    from runtime.shaderlib import ShaderError, load_program

    _write(tmp_path, "l.vert", "#version 450 core\nout vec3 v_a;\nvoid main() { v_a = vec3(1); gl_Position = vec4(0); }\n")
    _write(tmp_path, "l.frag", "#version 450 core\nin vec4 v_a;\nout vec4 c;\nvoid main() { c = v_a; }\n")
    with pytest.raises(ShaderError) as info:
        load_program(ctx, "l.vert", "l.frag", root=tmp_path)
    assert "\n" not in str(info.value)


def test_shaders_dir_is_the_repository_folder():
    from runtime.shaderlib import shaders_dir

    d = shaders_dir()
    assert (d / "shadows" / "volume" / "volume.geom").is_file()
    assert (d / "gbuffer" / "gbuffer.frag").is_file()


# -- camera --------------------------------------------------------------------------------

def test_camera_conventions():
    from runtime.camera import Camera, gl_bytes, look_at, perspective_infinite

    v = look_at((1.0, 2.0, 3.0), (1.0, 2.0, -7.0))
    assert np.allclose(v @ [1, 2, 3, 1], [0, 0, 0, 1], atol=1e-6)
    assert np.allclose(v @ [1, 2, -7, 1], [0, 0, -10, 1], atol=1e-5)
    p = perspective_infinite(60.0, 2.0, 0.1)
    clip = p @ [0.0, 0.0, -0.1, 1.0]
    assert np.isclose(clip[2] / clip[3], -1.0)  # near plane -> NDC -1
    far = p @ [0.0, 0.0, -1e7, 1.0]
    assert far[2] / far[3] < 1.0 and far[2] / far[3] > 1.0 - 1e-6
    direction = p @ np.array([0.3, 0.1, -1.0, 0.0], np.float32)
    assert direction[2] == direction[3]  # points at infinity land exactly on depth 1
    assert gl_bytes(p) == np.ascontiguousarray(p.T).tobytes()
    cam = Camera.look((0.0, 0.0, 5.0), (0.0, 0.0, 0.0), (4, 2), fov=90.0, near=0.1)
    rays = cam.pixel_rays()
    assert rays.shape == (2, 4, 3)
    # pixel (0, 0) is the top-left one: its centre ray points up-left
    assert rays[0, 0, 0] < 0 and rays[0, 0, 1] > 0
    px = cam.project(cam.eye + rays[1, 2] * 3.0)
    assert np.allclose(px, [[2.5, 1.5]], atol=1e-5)  # centre of column 2, row 1


def test_gbuffer_pixels_sample_pixel_centres(ctx):
    scene = S.build_scene({"box": S.split_box((1.0, 1.0, 1.0), (0.0, 0.5, 0.0))},
                          (0.0, 4.0, 1.0), (2.0, 2.5, 3.0), (0.0, 0.3, 0.0))
    out = S.render_hard(ctx, scene, (96, 64))
    cam = out["camera"]
    pos = out["position"]
    covered = pos[..., 3] > 0.5
    d = pos[..., :3].astype(np.float64) - cam.eye
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    cos = (d * cam.pixel_rays()).sum(-1)[covered]
    assert covered.mean() > 0.5
    assert np.all(cos > 1 - 1e-7), 1 - cos.min()
    assert np.all(pos[~covered] == 0.0)
    n = out["normal"][..., :3][covered]
    assert np.allclose(np.linalg.norm(n, axis=-1), 1.0, atol=2e-3)
    # normals face the camera
    assert np.all((n * -d[covered]).sum(-1) > -1e-3)


# -- stencil helper ------------------------------------------------------------------------

def test_depth_stencil_attachment_clear_and_read_back(ctx):
    from runtime.gl import stencil

    ds = stencil.DepthStencil(ctx, (7, 5))
    color = ctx.texture((7, 5), 4, dtype="f4")
    fbo = stencil.framebuffer(ctx, [color], ds)
    try:
        fbo.use()
        fbo.clear(depth=0.25)
        stencil.clear_stencil(fbo, 37)
        s = stencil.read_stencil(fbo)
        assert s.shape == (5, 7) and s.dtype == np.uint8 and np.all(s == 37)
        assert np.allclose(stencil.read_depth(fbo), 0.25, atol=1e-6)
        tex = ds.depth_texture()
        assert tex.size == (7, 5)
        # scissored draw region: stencil read-back is top row first
        fbo.scissor = (0, 4, 7, 1)  # GL row 4 = the top row
        ctx.enable_only(moderngl.NOTHING)
        from OpenGL import GL

        GL.glEnable(GL.GL_SCISSOR_TEST)
        GL.glClearStencil(9)
        GL.glClear(GL.GL_STENCIL_BUFFER_BIT)
        GL.glDisable(GL.GL_SCISSOR_TEST)
        fbo.scissor = None
        s = stencil.read_stencil(fbo)
        assert np.all(s[0] == 9) and np.all(s[1:] == 37)
        assert ctx.error == "GL_NO_ERROR"
    finally:
        stencil.release_framebuffer(ctx, fbo)
        color.release()
        glo = ds.glo
        ds.release()
    from OpenGL import GL

    assert not GL.glIsTexture(glo)


def test_gpu_scene_rejects_bad_adjacency(ctx):
    from runtime.gpu_scene import GpuScene
    from runtime.scene import Caster

    scene = S.build_scene({"box": S.split_box()}, (0, 4, 0), (2, 2, 2), (0, 0, 0))
    c = scene.casters[0]
    bad = c.adjacency.copy()
    bad[0, 1] = 10_000
    scene.casters[0] = Caster(c.name, c.positions, bad, c.center)
    with pytest.raises(PenumbraError, match="out of range"):
        GpuScene(ctx, scene)


# -- resources -----------------------------------------------------------------------------


def test_frames_and_release_do_not_leak(ctx):
    from runtime.camera import Camera
    from runtime.gl.readback import read_texture
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass
    from runtime.passes.shadows.volume import ShadowVolumePass

    scene = S.build_scene({"knot": S.torus_knot(segments=64, sides=8), "sheet": S.sheet()},
                          (0.5, 4.0, 1.0), (3.0, 3.0, 4.0), (0.0, 0.8, 0.0))
    size = (256, 144)
    base = live_gl_objects()
    for _ in range(2):  # build and release everything twice: back to the baseline
        gpu = GpuScene(ctx, scene)
        gb = GBufferPass(ctx, gpu, size)
        sv = ShadowVolumePass(ctx, gpu, gb.resources, scene.lights[0])
        ds_glo = gb.depth_stencil.glo
        sv.release()
        gb.release()
        gpu.release()
        assert live_gl_objects() == base
        from OpenGL import GL

        assert not GL.glIsTexture(ds_glo)

    gpu = GpuScene(ctx, scene)
    gb = GBufferPass(ctx, gpu, size)
    sv = ShadowVolumePass(ctx, gpu, gb.resources, scene.lights[0])
    cam = Camera.from_view(scene.views[0], size)
    try:
        def frames(n):
            for k in range(n):
                gb.run(cam)
                sv.run(cam)
                vis = read_texture(sv.textures["visibility"])
            return vis

        frames(10)
        objects, rss = live_gl_objects(), rss_mb()
        vis = frames(50)
        assert ctx.error == "GL_NO_ERROR"
        grown_objects, grown_rss = live_gl_objects() - objects, rss_mb() - rss
        print(f"\n[leaks] live GL objects {objects} -> +{grown_objects}; RSS {rss:.1f} MB -> +{grown_rss:.2f} MB over 50 frames")
        assert grown_objects == 0
        assert grown_rss < 8.0
        assert 0.0 < vis.mean() < 1.0
    finally:
        sv.release()
        gb.release()
        gpu.release()
    assert live_gl_objects() == base
