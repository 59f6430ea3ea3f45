"""Sphere lights drawn as particle systems: additive point sprites inside each light's sphere.

Purely visual (the demo's area light is shown as a particle system,
docs/techniques.md): the particles light nothing and cast nothing; every
light with ``type = "sphere"``, ``radius > 0`` and ``particles > 0`` gets
that many sprites, at fixed positions (:func:`particle_positions`), so every
frame and every run shows the same cloud.

Inputs: the G-buffer's ``depth_stencil`` (depth test LESS, no depth writes:
geometry in front hides the sprites). Modifies: adds to the frame's linear HDR ``beauty``
(blending ONE + ONE), before bloom and tonemapping, so bright sprites bloom.
Each sprite is a disc of diameter ``size`` metres (default
3 radius / particles^(1/3), about twice the mean spacing) at its depth,
radiance ``color · intensity / (π radius²) / particles^(1/3) · glow`` (the
sphere's own radiance spread over the layers a view ray crosses),
glow = exp(-4 ρ²) × (0.6 + 0.4 phase) with ρ the distance from the sprite's
centre (1 at its rim) and phase a fixed per-particle value in [0, 1).

GL state set by :meth:`run`: depth test LESS without depth writes, blending
ONE + ONE, program point size; all off again afterwards.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from runtime.camera import Camera, gl_bytes
from runtime.gl import stencil
from runtime.frame import RenderPass
from runtime.gl.uniforms import set_uniforms
from runtime.scene import Light
from runtime.shaderlib import load_program

GOLDEN = (1.0 + math.sqrt(5.0)) / 2.0
MAX_SPRITE_PX = 64.0


def particle_lights(lights) -> list[Light]:
    """The lights drawn as particles: sphere lights with radius > 0 and particles > 0."""
    return [light for light in lights if light.type == "sphere" and light.radius > 0 and light.particles > 0]


def particle_positions(count: int, center, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """(count, 3) float32 world positions inside the sphere and (count,) float32 phases in [0, 1).

    Deterministic (no RNG): particle i sits at radius 0.9 radius ((i + 0.5) / count)^(1/3)
    (uniform in volume) in the direction of point k = (i * 7919) mod count of a
    Fibonacci sphere of ``count`` points; its phase is frac(i * golden ratio²).
    """
    count = int(count)
    i = np.arange(count, dtype=np.float64)
    r = 0.9 * float(radius) * np.cbrt((i + 0.5) / max(count, 1))
    k = (np.arange(count, dtype=np.int64) * 7919) % max(count, 1)
    z = 1.0 - 2.0 * (k + 0.5) / max(count, 1)
    phi = 2.0 * math.pi * k / GOLDEN
    s = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    directions = np.stack([s * np.cos(phi), z, s * np.sin(phi)], axis=1)
    positions = np.asarray(center, np.float64) + directions * r[:, None]
    phase = np.modf(i * GOLDEN * GOLDEN)[0]
    return positions.astype(np.float32), phase.astype(np.float32)


class ParticlePass(RenderPass):
    name = "particles"
    inputs = ("depth_stencil",)
    modifies = ("beauty",)

    def __init__(self, ctx: moderngl.Context, resources, lights):
        self.ctx = ctx
        self.depth_stencil = resources["depth_stencil"]
        self.beauty = resources["beauty"]
        self.size = tuple(self.beauty.size)
        self._textures = {}
        self.program = self.vbo = self.vao = self.fbo = None
        self.draws: list[tuple[Light, int, int]] = []  # (light, first vertex, count)
        self.placed_at: dict[str, tuple[float, float, float]] = {}  # light name -> centre the VBO was built at
        try:
            self.program = load_program(ctx, "particles/particles.vert", "particles/particles.frag")
            data, first = [], 0
            for light in particle_lights(lights):
                positions, phase = particle_positions(light.particles, light.position, light.radius)
                data.append(np.hstack([positions, phase[:, None]]))
                self.draws.append((light, first, len(positions)))
                self.placed_at[light.name] = tuple(float(c) for c in light.position)
                first += len(positions)
            block = np.concatenate(data).astype(np.float32) if data else np.zeros((1, 4), np.float32)
            self.vbo = ctx.buffer(np.ascontiguousarray(block).tobytes())
            self.vao = ctx.vertex_array(self.program, [(self.vbo, "3f 1f", "in_position", "in_phase")])
            self.fbo = stencil.framebuffer(ctx, [self.beauty], self.depth_stencil)
        except BaseException:
            self.release()
            raise

    def run(self, camera: Camera) -> None:
        """Add every particle light's sprites to ``beauty``."""
        if not self.draws:
            return
        ctx = self.ctx
        fbo = self.fbo
        fbo.depth_mask = False
        fbo.use()
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        ctx.enable_only(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.PROGRAM_POINT_SIZE)
        ctx.depth_func = "<"
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.blend_equation = moderngl.FUNC_ADD
        prog = self.program
        set_uniforms(prog, {"u_view_proj": gl_bytes(camera.view_proj),
                            "u_px_per_metre": float(camera.proj[1, 1]) * self.size[1] / 2.0,
                            "u_max_px": MAX_SPRITE_PX})
        try:
            for light, first, count in self.draws:
                placed = self.placed_at[light.name]
                set_uniforms(prog, {"u_offset": tuple(float(c) - p for c, p in zip(light.position, placed))})
                layers = max(count, 1) ** (1.0 / 3.0)
                radiance = light.intensity / (math.pi * light.radius ** 2) / layers
                set_uniforms(prog, {"u_size": 3.0 * light.radius / layers,
                                    "u_radiance": tuple(float(c) * radiance for c in light.color)})
                self.vao.render(moderngl.POINTS, vertices=count, first=first)
        finally:
            ctx.enable_only(moderngl.NOTHING)
            fbo.depth_mask = True

    def set_light(self, light: Light) -> None:
        """Follow a light that moved (same name): its sprites keep their places relative to it."""
        self.draws = [(light if old.name == light.name else old, first, count) for old, first, count in self.draws]

    def release(self) -> None:
        stencil.release_framebuffer(self.ctx, self.fbo)
        self.fbo = None
        for obj in (self.vao, self.vbo, self.program):
            if obj is not None:
                obj.release()
        self.vao = self.vbo = self.program = None
