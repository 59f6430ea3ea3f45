"""The reflection composite: the frame's specular reflection, SSR or not (always in the frame).

Reads: ``lit`` (full lit radiance, including its environment-specular term),
``env_specular`` (exactly that term: occlusion × intensity × prefiltered(R,
specular_lod(roughness)) × (F0·A + B)), ``position``, ``normal``,
``albedo``, ``material`` (b: the occlusion), and with SSR also ``ssr`` and ``ssr_hit`` (for the
ordering; the ray length and the mip chains come from the
:class:`~runtime.passes.ssr.trace.SSRPass` object itself) and the
environment's ``specular`` cube and ``brdf_lut``.

Writes (RGBA32F, frame size):

- ``beauty`` = lit − env_specular + occlusion × (F0·A + B) × reflection on covered
  pixels, lit on the background (alpha as lit's); the material's occlusion weights
  the whole reflection, SSR and cube fallback alike, as it weights env_specular;
- ``reflection`` (AOV: RGB; alpha the SSR mask used: the on-screen share):
  cube = intensity × prefiltered(axis, specular_lod(roughness)) (``ambient``
  without an environment; axis the lighting's lookup direction); below the SSR
  pass's ``lobe_roughness`` (mirror-ray pixels) mix(cube, SSR colour at lod,
  SSR mask at lod), from it up (glossy pixels) cube + the resolve of the 4 × 4
  block's lobe rays (Σ w·A·(lit − env) / Σ w, w = the pixel's lobe / the ray's
  density: shaders/ssr/composite.frag ``resolve_glossy``; ``resolve_half`` from
  the 4 × 4 half-resolution texels on the pixels of class HALF), so the cube exactly
  where none of them hits anything; either blended back to the cube over the
  last ``CUTOFF_FADE`` of the roughness range below the cutoff; the cube alone
  with SSR off and where roughness ≥ cutoff; 0 on the background.

The mirror-ray lod follows the GGX cone footprint at the hit (shaders/ssr/composite.frag,
docs/ssr.md): radius_px = ``lod_scale`` · 2α·L·f_px / (|p − eye| + L).
With ``cube_from_lighting`` (the lighting pass importance-samples the
environment specular: :attr:`~runtime.passes.lighting.LightingPass.importance`)
cube = env_specular / (occlusion × (F0·A + B)), the lighting's own estimate, so that beauty
is still lit with SSR off and the reflection AOV is what lit holds.
Built with SSR, it hands the SSR pass the environment a lobe ray's hit replaces
(:meth:`~runtime.passes.ssr.trace.SSRPass.use_environment`).
With SSR the composite is drawn once per pixel class (``CLASS_PROGRAMS``: the same shader with
``PIXEL_CLASS``), each draw over its class's pixels (the SSR pass's class buffer as depth attachment,
test EQUAL, no writes; runtime/passes/ssr/classes.py), so that every pixel runs only its own path.
With the SSR pass's reuse over frames (:mod:`runtime.passes.ssr.reuse`) the reused pixels are drawn once more
(``REUSED_PROGRAM``: the history's reflection), and the run ends by saving the reflection and committing the
frame as the next one's history.
GL state set by :meth:`run`: no stencil, culling or blending, depth test as said; seamless cube maps on.
"""

from __future__ import annotations

from collections.abc import Mapping

import moderngl

from runtime.camera import Camera
from runtime.frame import Output, RenderPass, create_textures
from runtime.gl import stencil
from runtime.gl.uniforms import UniformError, set_uniforms
from runtime.gpu_environment import GpuEnvironment
from runtime.passes.lighting import DEFAULT_AMBIENT, DOMINANT_DIRECTION
from runtime.passes.ssr import classes
from runtime.passes.ssr.trace import SAME_NORMAL_COS
from runtime.shaderlib import load_program

DEFAULT_LOD_SCALE = 2.0  # calibrated against the glossy reference (docs/ssr.md)
CUTOFF_FADE = 0.1  # SSR fades out over the last 10 % of the roughness range below the cutoff
#: with SSR, the program of each pixel class (shaders/ssr/composite.frag's PIXEL_CLASS)
CLASS_PROGRAMS = {classes.NONE: 1, classes.MIRROR: 2, classes.GLOSSY: 3, classes.HALF: 4, classes.MULTI: 5,
                  classes.MULTI_FAST: 5}
REUSED_PROGRAM = 6  # with reuse over frames: every reused pixel's (drawn at NONE, depth test "<")

OUTPUTS = (
    Output("beauty", 4, "f4", "linear HDR radiance after the reflection composite (before particles, bloom)"),
    Output("reflection", 4, "f4", "specular reflection radiance: SSR blended with the prefiltered environment",
           channels=3),
)
_BASE_INPUTS = ("lit", "env_specular", "position", "normal", "albedo", "material")


class ReflectionCompositePass(RenderPass):
    name = "composite"
    outputs = OUTPUTS

    def __init__(self, ctx: moderngl.Context, resources: Mapping, environment: GpuEnvironment | None = None, *,
                 ssr=None, ambient=DEFAULT_AMBIENT, lod_scale: float = DEFAULT_LOD_SCALE,
                 dominant_direction: bool | None = None, cube_from_lighting: bool = False):
        self.ctx = ctx
        self.cube_from_lighting = bool(cube_from_lighting)
        # Must match the lighting pass's choice (default: the same module default), because the
        # composite replaces the cube term the lighting put in lit.
        self.dominant_direction = bool(DOMINANT_DIRECTION if dominant_direction is None else dominant_direction)
        self.environment = environment
        self.ssr = ssr
        self.ambient = tuple(float(c) for c in ambient)
        self.lod_scale = float(lod_scale)
        if ssr is not None:
            ssr.use_environment(environment, self.ambient)  # what a lobe ray's hit replaces
        self.inputs = _BASE_INPUTS + (("ssr", "ssr_hit") if ssr is not None else ())
        self._inputs = {name: resources[name] for name in _BASE_INPUTS}
        self.size = tuple(int(s) for s in self._inputs["lit"].size)
        self.program = self.fbo = self._vao = None
        self._class_programs = {}  # class code -> (program, vao), with SSR
        self._reused = None  # (program, vao) of the reused pixels, with SSR's reuse over frames (a moving camera's)
        self._reused_still = None  # ... a still camera's (REUSE_MOVING 0)
        self._textures = {}
        try:
            defines = {"SSR": int(ssr is not None),
                       "PREMULTIPLIED": int(ssr is None or ssr.mips.premultiplied)}
            self._textures = create_textures(ctx, OUTPUTS, self.size)
            colours = [self._textures["beauty"], self._textures["reflection"]]
            if ssr is None:
                self.program = load_program(ctx, "common/fullscreen.vert", "ssr/composite.frag", defines=defines)
                self._vao = ctx.vertex_array(self.program, [])
                self.fbo = ctx.framebuffer(color_attachments=colours)
            else:  # one program per pixel class, each drawn over its class's pixels
                built = {}  # PIXEL_CLASS -> (program, vao): classes that share a program draw it each
                for code, index in CLASS_PROGRAMS.items():
                    if index not in built:
                        program = classes.fullscreen_at(ctx, "ssr/composite.frag", {**defines, "PIXEL_CLASS": index})
                        built[index] = (program, ctx.vertex_array(program, []))
                    self._class_programs[code] = built[index]
                self._reused = self._reused_still = None
                if ssr.reuse is not None:  # the reused pixels: the history's reflection
                    program = classes.fullscreen_at(ctx, "ssr/composite.frag",
                                                    {**defines, "PIXEL_CLASS": REUSED_PROGRAM})
                    self._reused = (program, ctx.vertex_array(program, []))
                    program = classes.fullscreen_at(ctx, "ssr/composite.frag",
                                                    {**defines, "PIXEL_CLASS": REUSED_PROGRAM, "REUSE_MOVING": 0})
                    self._reused_still = (program, ctx.vertex_array(program, []))
                    ssr.reuse.use_reflection(self._textures["reflection"])
                self.fbo = ctx.framebuffer(color_attachments=colours, depth_attachment=ssr.classes.depth)
        except BaseException:
            self.release()
            raise

    def run(self, camera: Camera) -> None:
        ctx = self.ctx
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        ctx.enable_only(moderngl.NOTHING)
        values, optional = {}, ["u_specular", "u_brdf_lut", "u_specular_levels", "u_environment_intensity",
                                "u_ambient"]
        unit = 0
        for name in _BASE_INPUTS:
            self._inputs[name].use(unit)
            values[f"u_{name}"] = unit
            unit += 1
        env = self.environment
        values["u_specular"], values["u_brdf_lut"] = unit, unit + 1
        if env is not None:
            env.enable_seamless()
            env.specular.use(unit)
            env.brdf_lut.use(unit + 1)
        unit += 2
        values.update({
            "u_specular_levels": 1 if env is None else int(env.levels),
            "u_has_environment": int(env is not None),
            "u_environment_intensity": 1.0 if env is None else float(env.environment.intensity),
            "u_ambient": self.ambient,
            "u_eye": tuple(float(c) for c in camera.eye),
            "u_dominant_direction": int(self.dominant_direction),
            "u_cube_from_env_specular": int(self.cube_from_lighting),
        })
        ssr = self.ssr
        if ssr is not None:
            textures = [("u_ssr", ssr.resources["ssr"]), ("u_ray", ssr.ray),
                        ("u_colour_chain", ssr.mips.colour), ("u_aux_chain", ssr.mips.aux)]
            if ssr.lobe_rays:
                textures += [("u_sample_ray", ssr.sample_ray), ("u_sample_value", ssr.sample_value)]
            if ssr.half is not None:
                textures += [("u_half_key", ssr.half.key), ("u_half_ray", ssr.half.ray),
                             ("u_half_value", ssr.half.value), ("u_half_hits", ssr.half.hits)]
            if ssr.multi is not None:
                textures += [("u_multi_sum", ssr.multi.sum), ("u_multi_weight", ssr.multi.weight)]
                values["u_multi_neighbour_weight"] = ssr.multi_neighbour_weight
            for name, tex in textures:
                tex.use(unit)
                values[name] = unit
                unit += 1
            if ssr.reuse is not None:
                values.update(ssr.reuse.composite_values(unit))
                unit += ssr.reuse.COMPOSITE_UNITS
            values.update({
                "u_chain_max_lod": ssr.mips.max_lod,
                "u_cutoff": float(ssr.settings.roughness_cutoff), "u_cutoff_fade": CUTOFF_FADE,
                "u_focal_px": float(camera.proj[1, 1]) * 0.5 * self.size[1],
                "u_lod_scale": self.lod_scale,
                "u_same_normal_cos": SAME_NORMAL_COS,
                "u_size": tuple(float(c) for c in self.size),
            })
        if ssr is None:
            set_uniforms(self.program, values, optional=optional)
            self.fbo.use()
            self._vao.render(moderngl.TRIANGLES, vertices=3)
            return
        # each class's program uses some of the values: every name must be used by one of them
        programs = list(self._class_programs.values()) \
            + ([self._reused, self._reused_still] if self._reused is not None else [])
        unused = set(values) - {name for program, _ in programs for name in values
                                if name in program} - set(optional)
        if unused:
            raise UniformError(f"ssr/composite.frag: no active uniform {sorted(unused)[0]!r} in any class program")
        classes.clear_colours(self.fbo)
        for code, (program, vao) in self._class_programs.items():
            set_uniforms(program, values, optional=values)
            classes.draw_class(ctx, self.fbo, vao, code, "==")
        if ssr.reuse is not None:
            if ssr.reuse.use_history:
                program, vao = self._reused_still if ssr.reuse.still else self._reused
                set_uniforms(program, values, optional=values)
                classes.draw_class(ctx, self.fbo, vao, classes.NONE, "<")
            ssr.reuse.composite_done()
            ssr.reuse.save_reflection()
            ssr.reuse.commit(camera)  # this frame is the next one's history

    def release(self) -> None:
        if self._vao is not None:
            self._vao.release()
        for program, vao in {id(pair[0]): pair for pair in self._class_programs.values()}.values():
            vao.release()
            program.release()
        self._class_programs = {}
        for pair in (self._reused, self._reused_still):
            if pair is not None:
                pair[1].release()
                pair[0].release()
        self._reused = self._reused_still = None
        stencil.release_framebuffer(self.ctx, self.fbo)
        for tex in self._textures.values():
            tex.release()
        self._textures = {}
        if self.program is not None:
            self.program.release()
        self._vao = self.fbo = self.program = None
