"""PBR lighting: image based lighting clear, then one additive full-screen draw per light.

Inputs: the G-buffer's ``position``, ``normal``, ``albedo``, ``material`` (b: the occlusion of the
image-based lighting) and ``emission``;
each light's ``visibility:<light>`` (R32F, from whatever shadow pass the
light uses); the environment's ``irradiance``, ``diffuse`` and ``specular`` cubes and
``brdf_lut`` (a :class:`~runtime.gpu_environment.GpuEnvironment`, or None).
Outputs (:data:`OUTPUTS`):

- ``lit`` RGBA32F linear HDR radiance of the covered pixels (alpha 1
  covered, 0 background; the background's RGB is left 0 for the skybox
  pass, which adds to ``lit``); the AOV ``ssr_source`` is this frame once the
  skybox is in it, the colour that reflection rays read; the surfaces' emission is in it;
- ``env_specular`` RGBA32F: RGB = the environment-specular term that ``lit``
  contains (intensity × prefiltered cube × (F0·A + B)), kept apart so that
  the reflection composite can replace it by the screen-space reflection
  without counting it twice; alpha 1 covered;
- ``direct`` RGBA32F (with ``direct=True``: :data:`DIRECT`): RGB = the lights' term that ``lit`` contains (the sum
  over the lights of BRDF × irradiance × visibility), kept apart so that the SSR trace can re-shade a hit's
  lights toward its ray (docs/ssr.md, "The lights toward the ray"); 0 on the background.

Model (formulas in docs/runtime.md, code in ``shaders/lighting/brdf.glsl``):
one BRDF for lights and environment: Cook-Torrance with the GGX NDF (α =
roughness², perceptual roughness clamped to ≥ 0.045 for lights),
height-correlated Smith visibility (Heitz 2014), Schlick Fresnel with F0 =
mix(0.04, base colour, metallic); plus the Kulla–Conty multiple-scattering
lobe F_ms (1 − E(n·v))(1 − E(n·l)) / (π (1 − E_avg)) and the reciprocal
diffuse (1 − metallic) c/π (1 − e_d(n·v))(1 − e_d(n·l)) / (1 − e_d,avg), e_d
the dielectric layer's whole specular albedo. The albedos come from the split-sum LUT (at n·v and
n·l) and its per-roughness moments (a second, 1 × S texture). A point light of
``color`` × ``intensity`` gives irradiance ``color·intensity·n·l / d²`` at
distance d, times its visibility. IBL (``shaders/lighting/environment.frag``):
specular = prefiltered(R, lod = specular_lod(r)) × (F0·A + B) (r(2 − r)·(levels − 1), and below mip 1 the
lobe's footprint: ``penumbra_core.ibl.specular_lookup_lod``),
multiple = F_ms (1 − E) × irradiance-cube(n) (which holds E/π), diffuse = (1 − metallic)
(1 − e_d) base colour × D_r(n), the environment's diffuse cubes (the radiance through the BRDF's
diffuse kernel at roughness nodes, bake/ibl/diffuse.py) interpolated linearly in roughness. R is the mirror
direction, or the specular dominant direction when ``dominant_direction``.
With ``ibl_specular.specular == "importance"`` (and an environment) the
prefiltered lookup becomes filtered importance sampling
(``shaders/lighting/ibl_importance.glsl``; Křivánek & Colbert 2008):
``ibl_specular.samples`` fixed Hammersley GGX visible-normal samples of the
environment's box-filtered ``radiance`` cube, each at the mip its pdf's solid
angle asks for, averaged with the weights G2/G1 (× F(v·h) with
:data:`IMPORTANCE_FRESNEL_WEIGHTS`), times (F0·A + B) as before, plus the
skybox's two bright tiers (a sun, windows: :data:`runtime.gpu_environment.BRIGHT_TIERS`) summed exactly
from their texel lists where the lobe is about a texel wide or wider (sampled from their cubes where it is
narrower); where the multiple-scattering lobe is a visible share of the light (the metals) its irradiance
cube is replaced by the environment through the lobe's own kernel (1 − E(n·l)) / (1 − E_avg):
:func:`multiple_samples` cosine samples plus the lists; the diffuse term stays as it is.
Without an environment the scene sits in a uniform environment of radiance
``ambient`` (default :data:`DEFAULT_AMBIENT`, dim grey-blue; (0, 0, 0)
gives direct light only), with (A, B) at n·v from Karis' analytic fit and
the lights' albedos from the pass's own small LUT (:func:`fallback_lut`).
The material's occlusion (G-buffer ``material`` b: 1 + strength × (occlusion map R − 1), glTF's
``occlusionTexture``) multiplies the specular, multiple-scattering and diffuse environment terms (and
so ``env_specular``), never the lights; the G-buffer's ``emission`` is added to ``lit`` in the same
draw, unoccluded and unshadowed (it blooms with the rest of ``beauty``).

GL state set by :meth:`run`: no depth or stencil test, no culling, seamless
cube maps on; blending off for the environment clear, ONE + ONE for the lights.
"""

from __future__ import annotations

from functools import lru_cache

from pathlib import Path

import moderngl
import numpy as np

from penumbra_core.ibl import MAX_DIFFUSE_CUBES
from penumbra_core.records import spot_cone
from penumbra_core.render_settings import IBLSpecularSettings
from runtime import culling
from runtime.camera import Camera
from runtime.frame import Output, RenderPass, create_textures
from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.gpu_environment import GpuEnvironment, lut_texture, moments_texture
from runtime.scene import Light
from runtime.shaderlib import load_program

DEFAULT_AMBIENT = (0.03, 0.03, 0.035)  # linear radiance of the stand-in uniform environment

OUTPUTS = (
    Output("lit", 4, "f4", "lighting (direct + image based) plus the skybox: linear HDR radiance",
           channels=3, aliases=("ssr_source",)),
    Output("env_specular", 4, "f4", "the environment-specular term inside lit (prefiltered x (F0 A + B))",
           channels=3),
)
#: the lights' term alone (``LightingPass(direct=True)``: the SSR trace re-shades it toward its rays)
DIRECT = Output("direct", 4, "f4", "the lights' direct term inside lit (BRDF x irradiance x visibility, all lights)",
                channels=3)
GBUFFER_INPUTS = ("position", "normal", "albedo", "material")
#: G-buffer targets only the environment (image-based) draw reads: the emission it adds to ``lit``.
ENVIRONMENT_INPUTS = ("emission",)
_ENV_UNITS = {"u_irradiance": 4, "u_specular": 5, "u_brdf_lut": 6, "u_brdf_moments": 7}
#: Units of the diffuse irradiance cubes (``u_diffuse[k]``), one per roughness node.
_DIFFUSE_UNITS = tuple(range(8, 8 + MAX_DIFFUSE_CUBES))
_RADIANCE_UNIT = 8 + MAX_DIFFUSE_CUBES
_RADIANCE_BRIGHT_UNITS = (_RADIANCE_UNIT + 1, _RADIANCE_UNIT + 2)
_BRIGHT_TEXELS_UNITS = (_RADIANCE_UNIT + 3, _RADIANCE_UNIT + 4)
_EMISSION_UNIT = _RADIANCE_UNIT + 5
_VISIBILITY_UNIT = 4
_DIRECT_LUT_UNITS = {"u_brdf_lut": 5, "u_brdf_moments": 6}
#: Look the prefiltered cube up along the specular dominant direction (Lagarde & de Rousiers 2014)
#: instead of the mirror direction (on: it measures better against the path-traced reference,
#: docs/runtime.md). The reflection composite follows the lighting pass's choice, so the two agree.
DOMINANT_DIRECTION = True
#: Importance-sampled specular: weight each sample by F(v·h) G2/G1 (True) or by G2/G1 alone, leaving all
#: of F to the LUT's F0·A + B (False). Measured against the path-traced reference (docs/runtime.md).
IMPORTANCE_FRESNEL_WEIGHTS = True
#: Importance-sampled specular: the mip bias in lod = 0.5 log2(Ω_s / Ω_p) + bias. Křivánek & Colbert use +1;
#: against the path-traced reference (small configuration, 16–64 samples) +1 blurs the windows and the sun
#: over too many texels, 0 and −0.5 measure best, −0.5 at 16 samples (docs/runtime.md).
IMPORTANCE_LOD_BIAS = -0.5
#: Importance sampling: the multiple-scattering lobe is sampled too, with one cosine-distributed sample of its
#: own kernel (1 − E(n·l)) per this many specular samples (at least one), plus the bright lists summed
#: exactly through it; 0: it is the irradiance cube's, as in the split sum (docs/runtime.md).
IMPORTANCE_MULTIPLE_DIVISOR = 4


def multiple_samples(samples: int) -> int:
    """Cosine samples of the multiple-scattering lobe per pixel for ``samples`` specular samples
    (:data:`IMPORTANCE_MULTIPLE_DIVISOR`; 0: the irradiance cube)."""
    return max(1, samples // IMPORTANCE_MULTIPLE_DIVISOR) if IMPORTANCE_MULTIPLE_DIVISOR > 0 else 0


FALLBACK_LUT = Path(__file__).resolve().parents[1] / "data" / "brdf_lut_32.npy"


@lru_cache(maxsize=1)
def fallback_lut() -> np.ndarray:
    """(32, 32, 2) float32 split-sum LUT for scenes without an environment: the bake's
    ``bake.ibl.brdf_lut(32, 512)``, shipped as a file because the runtime never imports the bake
    (tests/test_pbr.py checks the file against the bake's function; ``python -m scripts.fallback_lut``
    writes it again)."""
    return np.load(FALLBACK_LUT)


def light_uniforms(light: Light) -> dict:
    """The uniforms of ``shaders/common/light.glsl`` and direct.frag for ``light``: ``u_light`` the
    homogeneous light, ``u_light_radiance`` colour × intensity, ``u_spot_direction`` and ``u_spot_cone``
    (scale, offset) of glTF's cone falloff ((0, 1), no falloff, unless a spot), ``u_light_range`` the
    range window's range in metres (0: unbounded; always 0 for a directional light)."""
    light = light.normalized()
    cone = spot_cone(light.inner_cone, light.outer_cone) if light.is_spot else (0.0, 1.0)
    return {"u_light": light.homogeneous(),
            "u_light_radiance": tuple(float(c) * light.intensity for c in light.color),
            "u_spot_direction": light.direction, "u_spot_cone": cone,
            "u_light_range": 0.0 if light.is_directional else float(light.range)}


def visibility_name(light: Light) -> str:
    """The resource holding ``light``'s visibility (written by its shadow pass)."""
    return f"visibility:{light.name}"


class FollowsLights:
    """What a pass that reads the lights and their ``visibility:<light>`` textures (attributes ``lights`` and
    ``visibility``, in one order) does when a light moves or its shadow pass is replaced: the lighting pass and
    the SSR trace, which re-shades its hits with the same lights."""

    def set_light(self, light: Light) -> None:
        """Use ``light`` in the next frames in place of the light of the same name."""
        self.lights = [light if old.name == light.name else old for old in self.lights]

    def rebind(self, resources) -> None:
        """Take the lights' ``visibility:<light>`` textures from ``resources`` again (a light's shadow
        pass was replaced: :meth:`runtime.renderer.Renderer.set_shadow_method`)."""
        self.visibility = [resources[visibility_name(light)] for light in self.lights]


class LightingPass(FollowsLights, RenderPass):
    name = "lighting"
    outputs = OUTPUTS  # the instance's add DIRECT with ``direct``

    def __init__(self, ctx: moderngl.Context, resources, lights, environment: GpuEnvironment | None = None, *,
                 ambient=DEFAULT_AMBIENT, dominant_direction: bool | None = None,
                 ibl_specular: IBLSpecularSettings | None = None, direct: bool = False):
        self.ctx = ctx
        self.outputs = OUTPUTS + ((DIRECT,) if direct else ())
        self.lights = list(lights)
        self.inputs = GBUFFER_INPUTS + ENVIRONMENT_INPUTS + tuple(visibility_name(light) for light in self.lights)
        self.gbuffer = {name: resources[name] for name in GBUFFER_INPUTS}
        self.emission = resources["emission"]
        self.visibility = [resources[visibility_name(light)] for light in self.lights]
        self.environment = environment
        self.size = tuple(self.gbuffer["position"].size)
        self.ambient = tuple(float(c) for c in ambient)
        self.dominant_direction = bool(DOMINANT_DIRECTION if dominant_direction is None else dominant_direction)
        self.ibl_specular = ibl_specular if ibl_specular is not None else IBLSpecularSettings()
        #: True when the environment specular is importance sampled (an environment and the "importance"
        #: method): env_specular is then not the prefiltered cube's term, and the composite takes its
        #: cube fallback from env_specular itself.
        self.importance = environment is not None and self.ibl_specular.specular == "importance"
        self.environment_program = self.direct_program = None
        self._own_lut = self._own_moments = None
        self._textures = {}
        self.environment_fbo = self.direct_fbo = self._direct_clear_fbo = None
        self._vaos: list[moderngl.VertexArray] = []
        try:
            self.environment_program = load_program(ctx, "common/fullscreen.vert", "lighting/environment.frag",
                                                    defines={"IMPORTANCE": int(self.importance)})
            if self.importance:
                environment.radiance_cube()
            self.direct_program = load_program(ctx, "common/fullscreen.vert", "lighting/direct.frag")
            self._textures = create_textures(ctx, self.outputs, self.size)
            if environment is None:
                self._own_lut = lut_texture(ctx, fallback_lut())
                self._own_moments = moments_texture(ctx, fallback_lut())
            self.environment_fbo = ctx.framebuffer(
                color_attachments=[self._textures["lit"], self._textures["env_specular"]])
            lights_targets = [self._textures["lit"]] + ([self._textures["direct"]] if direct else [])
            self.direct_fbo = ctx.framebuffer(color_attachments=lights_targets)  # direct.frag: outputs 0, 1
            if direct:
                self._direct_clear_fbo = ctx.framebuffer(color_attachments=[self._textures["direct"]])
            self._environment_vao = ctx.vertex_array(self.environment_program, [])
            self._direct_vao = ctx.vertex_array(self.direct_program, [])
            self._vaos = [self._environment_vao, self._direct_vao]
        except BaseException:
            self.release()
            raise

    @property
    def textures(self) -> dict[str, moderngl.Texture]:
        return dict(self._textures)

    def _bind_gbuffer(self, program: moderngl.Program, names) -> dict:
        units = {}
        for unit, name in enumerate(names):
            self.gbuffer[name].use(unit)
            units[f"u_{name}"] = unit
        return units

    def _run_environment(self, camera: Camera) -> None:
        program = self.environment_program
        values = self._bind_gbuffer(program, GBUFFER_INPUTS)
        self.emission.use(_EMISSION_UNIT)
        values["u_emission"] = _EMISSION_UNIT
        env = self.environment
        if env is not None:
            env.enable_seamless()
            env.irradiance.use(_ENV_UNITS["u_irradiance"])
            env.specular.use(_ENV_UNITS["u_specular"])
            env.brdf_lut.use(_ENV_UNITS["u_brdf_lut"])
            values["u_specular_levels"] = env.levels
            cubes = env.diffuse_cubes
            for k, unit in enumerate(_DIFFUSE_UNITS):
                cubes[min(k, len(cubes) - 1)].use(unit)  # unused units get a cube too: one sampler type each
            nodes = env.diffuse_roughness
            values.update(u_diffuse_count=len(nodes),
                          u_diffuse_roughness=tuple(nodes) + (1.0,) * (MAX_DIFFUSE_CUBES - len(nodes)))
        self._lut_textures[1].use(_ENV_UNITS["u_brdf_moments"])
        # The samplers get their units even without an environment: two sampler types left on
        # unit 0 make the draw an invalid operation.
        values.update(_ENV_UNITS)
        values["u_diffuse"] = _DIFFUSE_UNITS
        values.update(u_environment_intensity=1.0 if env is None else float(env.environment.intensity),
                      u_has_environment=int(env is not None), u_ambient=self.ambient,
                      u_dominant_direction=int(self.dominant_direction),
                      u_eye=tuple(float(c) for c in camera.eye))
        optional = () if env is not None else ("u_specular_levels",)
        if self.importance:
            env.radiance.use(_RADIANCE_UNIT)
            for tier, cube_unit, list_unit in zip(env.bright, _RADIANCE_BRIGHT_UNITS, _BRIGHT_TEXELS_UNITS):
                tier.cube.use(cube_unit)
                tier.texels.use(list_unit)
            values.update(u_radiance=_RADIANCE_UNIT, u_radiance_bright=_RADIANCE_BRIGHT_UNITS,
                          u_bright_texels=_BRIGHT_TEXELS_UNITS, u_bright_count=tuple(t.count for t in env.bright),
                          u_bright_width=tuple(float(t.width) for t in env.bright),
                          u_radiance_levels=env.radiance_levels,
                          u_samples=int(self.ibl_specular.samples),
                          u_fresnel_weights=int(IMPORTANCE_FRESNEL_WEIGHTS), u_lod_bias=float(IMPORTANCE_LOD_BIAS),
                          u_multiple_samples=multiple_samples(int(self.ibl_specular.samples)))
            # the prefiltered cube and the lookup direction are not read
            optional = ("u_specular", "u_specular_levels", "u_dominant_direction")
        set_uniforms(program, values, optional=optional)
        self._environment_vao.render(moderngl.TRIANGLES, vertices=3)

    @property
    def _lut_textures(self):
        """(LUT, moments) textures: the environment's, or the pass's own without one."""
        if self.environment is not None:
            return self.environment.brdf_lut, self.environment.brdf_moments
        return self._own_lut, self._own_moments

    def run(self, camera: Camera) -> None:
        """Image based lighting into ``lit`` and ``env_specular``, then every light added on top."""
        ctx = self.ctx
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        ctx.enable_only(moderngl.NOTHING)
        self.environment_fbo.use()
        self._run_environment(camera)
        if self._direct_clear_fbo is not None:
            self._direct_clear_fbo.clear()  # the lights add to it as to lit

        program = self.direct_program
        values = self._bind_gbuffer(program, GBUFFER_INPUTS)
        lut, moments = self._lut_textures
        lut.use(_DIRECT_LUT_UNITS["u_brdf_lut"])
        moments.use(_DIRECT_LUT_UNITS["u_brdf_moments"])
        values.update(_DIRECT_LUT_UNITS)
        values.update(u_eye=tuple(float(c) for c in camera.eye), u_visibility=_VISIBILITY_UNIT)
        set_uniforms(program, values)
        self.direct_fbo.use()
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.blend_equation = moderngl.FUNC_ADD
        try:
            for light, visibility in zip(self.lights, self.visibility):
                rect = culling.range_scissor(light, camera)
                if culling.rect_is_empty(rect):
                    continue  # the range sphere is off screen: the light adds nothing
                ctx.scissor = rect  # outside the range sphere's rectangle the window is 0: exact
                visibility.use(_VISIBILITY_UNIT)
                set_uniforms(program, light_uniforms(light))
                self._direct_vao.render(moderngl.TRIANGLES, vertices=3)
        finally:
            ctx.scissor = None
        ctx.disable(moderngl.BLEND)

    def release(self) -> None:
        for vao in self._vaos:
            vao.release()
        self._vaos = []
        for fbo in (self.environment_fbo, self.direct_fbo, self._direct_clear_fbo):
            stencil.release_framebuffer(self.ctx, fbo)
        self.environment_fbo = self.direct_fbo = self._direct_clear_fbo = None
        for obj in (*self._textures.values(), self._own_lut, self._own_moments, self.environment_program,
                    self.direct_program):
            if obj is not None:
                obj.release()
        self._textures = {}
        self._own_lut = self._own_moments = None
        self.environment_program = self.direct_program = None
