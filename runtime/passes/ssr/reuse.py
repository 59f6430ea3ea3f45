"""Reuse over frames (docs/ssr.md, "Reuse over frames"): each pixel that sends rays traces and resolves them
once every ``period`` frames (``SSRSettings.temporal_frames``) and takes its previous result in between,
where that result is still valid.

Per frame, with a history (the previous frame completed, :meth:`FrameReuse.commit`, and nothing reset it):

1. the Hi-Z level-0 pass (``shaders/ssr/hiz_level0.frag`` with ``REUSE`` 1) classifies every pixel as before
   and gives a pixel of a class that sends rays its reused code (``classes.REUSED``) where its
   phase (``shaders/ssr/reuse.glsl``: the 2 × 2 Bayer index of the pixel's tile; on class HALF that of its
   half-resolution texel's tile of the half trace's layout, so that each SIMD group of the half trace is fresh
   or reused as a whole in either layout) is not this frame's and its history is valid: its point
   reprojects into the previous frame onto a texel of the same class, younger than ``period`` − 1 frames,
   that showed the same surface, and the view direction at the point turned by at most ``turn`` × α since
   the result was computed. With the camera moving, a pixel of the ``follow_classes`` first tries the texel
   its reflection's virtual image reprojects to (``reuse.glsl``'s ``reuse_source``: the surface point plus the
   view direction times the history's ray length there, ``follow`` times), valid where the history's hit there
   is where this pixel's ray finds it (``reuse_px`` pixels; a lobe ray's ``turn`` × α); it marks that choice
   in bit 31 of its key, which the copy and the composite read, so that all take the same texel. It writes
   each pixel's key for the next frame (``keys``: an RGBA32UI colour target, a ping-pong pair: the point,
   the class, the result's age and the normal; the eyes of the last frames are uniforms);
2. the trace passes skip the reused pixels (their codes are above every class they draw); :meth:`copy_full`
   writes the reused pixels' full-resolution targets from the history at the texel they reproject to, and
   :meth:`copy_half` the reused half-resolution texels' (the neighbours' resolves and the mip chain read
   them);
3. the composite draws the reused pixels with its program of class 6: the history's ``reflection`` where
   the point reprojects to (bilinear where the camera moved, ``bilinear``; else the texel), ``beauty`` from
   it as for the other classes;
4. :meth:`save_trace` (step ``ssr:history``) and :meth:`save_reflection` copy this frame's targets and
   reflection into the history (the ray length after the composite, which reads its history too), and
   :meth:`commit` takes the camera as the history's.
5. with a still camera (:attr:`FrameReuse.still`) the traces keep their targets (:attr:`FrameReuse.keeps_targets`:
   no clear, no copy), the history copies are skipped once the frames repeat themselves
   (:attr:`FrameReuse.settled`), and the mip chains are kept for up to ``period`` − 1 frames
   (:meth:`FrameReuse.chains_current`).
6. a settled frame (:attr:`FrameReuse.shortcut`) runs no level-0 pass: it keeps the last frame's pyramid and
   writes the class buffer from the last keys' classes and the phases (:meth:`FrameReuse.settled_classes`),
   writes no keys (the next frame that moves derives their ages) and keeps the hit mask's mips.

Without a history every pixel is fresh, so the first frame is today's frame; with a still camera every
reused value is the one the pixel would compute (the same samples, inputs and neighbours), so every frame is.
"""

from __future__ import annotations

import moderngl
import numpy as np

from runtime.camera import Camera, gl_bytes
from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.passes.ssr import classes
from runtime.shaderlib import load_program

#: a result is reused while the view direction at its point turned by at most this × α (radians) since it
#: was computed (α = roughness²; docs/ssr-measurements.md "Reuse over frames" gives the measurements)
TURN = 0.5
#: with the camera moving, a full-resolution class's result is taken where its reflection's virtual image (the
#: surface point + the view direction × the history's ray length) reprojects to, found this many times from the
#: surface point's texel (shaders/ssr/reuse.glsl, reuse_source; 0: the surface point's texel, the view-turn test).
#: Off by default: on llvmpipe the follow test costs every pixel of a moving frame more than the traces it saves
#: (demo main moving 0.66x against 0.56x the SSR-off frame, reflections 0.61x against 0.47x;
#: docs/ssr-measurements.md "Under a moving camera"), though it keeps the accuracy targets; pass reuse_follow=1
#: to use it
FOLLOW = 0
#: a followed result is reused while its hit lies within this many pixels (at the hit) of where this pixel's ray
#: would find it, or within TURN × α in angle (hiz_level0.frag, reusable)
REUSE_PX = 1.0
#: the classes whose reused results follow the reflection with the camera moving (FOLLOW) where that result is
#: valid (else, and always for class half, whose texels have no ray length: the surface point's texel and the
#: view-turn test; the level-0 pass marks its choice in bit 31 of the pixel's key, which the copy and the
#: composite read)
FOLLOW_CLASSES = (classes.MIRROR, classes.GLOSSY, classes.MULTI, classes.MULTI_FAST)
#: the pixels (and half-resolution texels) share their phase over tiles of this many a side (a power of 2):
#: llvmpipe shades blocks of 4 x 4 pixels together, so a phase per pixel would save no shading at all
PHASE_TILE = 4
#: the composite reads a reused pixel's history reflection bilinearly where the camera moved (False: the texel
#: alone; with a still camera always the texel, so that the frame stays exact)
BILINEAR = True
#: a settled frame (:attr:`FrameReuse.settled`) keeps the Hi-Z pyramid the last frame built and writes the class
#: buffer from the last keys' classes and the phases (:meth:`FrameReuse.settled_classes`: every pixel that sends
#: rays and is not of this frame's phase is reused, what the history's checks find there while the frames repeat
#: themselves), writes no keys (the last ones written hold this camera's points, classes and normals; the next
#: frame that reads them derives the ages from the phases) and keeps the half trace's hit mask's mips (False:
#: the level-0 pass, its checks and keys, and the mips every frame; the same output: tests/test_ssr_reuse.py)
SETTLED_SHORTCUT = True
KEY_UNIT = 4  # the level-0 pass reads the previous keys from this texture unit (0-3 are its own)
EYES = 16  # the level-0 pass knows the eyes of this many frames before (the most a result's age reaches)


def _like(ctx: moderngl.Context, texture: moderngl.Texture) -> moderngl.Texture:
    """A nearest-filtered texture of ``texture``'s size, components and dtype (level 0 only)."""
    copy = ctx.texture(texture.size, texture.components, dtype=texture.dtype)
    copy.filter = (moderngl.NEAREST, moderngl.NEAREST)
    copy.repeat_x = copy.repeat_y = False
    return copy


class FrameReuse:
    """The history of an :class:`~runtime.passes.ssr.trace.SSRPass` and its copy passes.

    ``targets``: the full-resolution trace's colour targets (``ssr``, ``ssr_hit``, ``ray`` and with lobe rays
    ``sample_ray``, ``sample_value``) and ``trace_fbo`` theirs (with the class buffer); ``half``: the
    :class:`~runtime.passes.ssr.trace.HalfTrace` or None; ``pixel_classes`` the
    :class:`~runtime.passes.ssr.classes.PixelClasses`."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], period: int, targets: list,
                 trace_fbo: moderngl.Framebuffer, pixel_classes, half=None, turn: float = TURN,
                 phase_tile: int = PHASE_TILE, bilinear: bool = BILINEAR, settled_shortcut: bool | None = None,
                 follow: int = FOLLOW, reuse_px: float = REUSE_PX, follow_classes=FOLLOW_CLASSES):
        if int(period) < 2:
            raise ValueError(f"ssr temporal_frames {period!r}: reuse needs a period of at least 2")
        self.ctx = ctx
        self.size = (int(size[0]), int(size[1]))
        self.period = int(period)
        if int(phase_tile) < 1 or int(phase_tile) & (int(phase_tile) - 1):
            raise ValueError(f"ssr reuse phase_tile {phase_tile!r}: expected a power of 2")
        self.phase_shift = int(phase_tile).bit_length() - 1
        # the half-resolution texels' phase tiles (texels a side, log2): the half trace's layout tiles
        # (shaders/ssr/reuse.glsl), or without them (half_tile 0) the pixels' tiles counted in texels
        half_tile = int(pixel_classes.half_tile)
        if half_tile & (half_tile - 1):
            raise ValueError(f"ssr half_tile {half_tile!r}: expected a power of 2")
        self.half_phase_shift = half_tile.bit_length() - 1 if half_tile else self.phase_shift
        self.turn = float(turn)
        if int(follow) < 0 or reuse_px < 0:
            raise ValueError(f"ssr reuse follow {follow!r} / reuse_px {reuse_px!r}: expected >= 0")
        self.follow = int(follow)
        self.reuse_px = float(reuse_px)
        if any(c not in classes.RAY_CLASSES for c in follow_classes) or classes.HALF in follow_classes:
            raise ValueError(f"ssr reuse follow_classes {follow_classes!r}: expected full-resolution ray classes")
        self.follow_classes = tuple(follow_classes)
        self.eye = None  # this frame's eye (begin_camera)
        self.bilinear = bool(bilinear)
        self.settled_shortcut = SETTLED_SHORTCUT if settled_shortcut is None else bool(settled_shortcut)
        self.targets = list(targets)
        self.trace_fbo = trace_fbo
        self.pixel_classes = pixel_classes
        self.half = half
        self.frame = 0  # frames committed
        self.current = 0  # which key of each pair this frame writes
        self.keys_frame = 0  # the committed frame (0, 1, ...) that wrote the keys the next frame reads
        self.valid = False  # a committed frame's history, not reset since
        self.use_history = False  # this frame's: valid at begin()
        self.still = False  # this frame's: a history, and the camera where the history's was
        self.still_count = 0  # this frame's: how many frames, this one included, the camera has stood still
        # (counted from a frame that moved; a frame without history counts as 2 periods)
        self.chain_age = None  # frames since the mip chains were built (committed frames; None: unknown)
        self.chain_still = 0  # ... the still_count of the frame that built them
        self._chain_built = None  # the still_count of this frame if it built them
        self.prev_eye = None
        self.eyes = []  # the committed frames' eyes, the last first (at most EYES)
        self.prev_view_proj = np.eye(4, dtype=np.float32)
        self._objects = []
        try:
            # bound to the units of the integer textures read (a sampler object another pass left bound there,
            # e.g. a linear one, would make them incomplete: they would read 0)
            self.nearest = self._own(ctx.sampler(filter=(moderngl.NEAREST, moderngl.NEAREST), repeat_x=False,
                                                 repeat_y=False))
            self.keys = [self._own(ctx.texture(self.size, 4, dtype="u4")) for _ in range(2)]
            for key in self.keys:
                key.filter = (moderngl.NEAREST, moderngl.NEAREST)
            # a settled frame's class buffer (settled_classes)
            self._classes_fbo = self._own(ctx.framebuffer(depth_attachment=pixel_classes.depth))
            self.classes_program = self._own(load_program(ctx, "common/fullscreen.vert", "ssr/reuse_classes.frag"))
            self.classes_vao = self._own(ctx.vertex_array(self.classes_program, []))
            self.prev_targets = [self._own(_like(ctx, t)) for t in self.targets]
            lobe = len(self.targets) > 3
            self.copy_program = self._own(classes.fullscreen_at(ctx, "ssr/reuse_copy.frag", {"LOBE": int(lobe)}))
            self.copy_vao = self._own(ctx.vertex_array(self.copy_program, []))
            self._saves = [self._pair(src, dst) for src, dst in zip(self.targets, self.prev_targets)]
            # the ray length's history is saved after the composite (save_reflection), which reads it as the
            # level-0 pass and the copy did (reuse_source)
            self._ray_save = self._saves.pop(2)
            if half is not None:
                self.prev_half = [self._own(_like(ctx, t)) for t in (half.key, half.ray, half.value, half.hits)]
                self.half_program = self._own(classes.fullscreen_at(ctx, "ssr/reuse_copy_half.frag",
                                                                    {"HALF_TILE": pixel_classes.half_tile}))
                self.half_vao = self._own(ctx.vertex_array(self.half_program, []))
                self._saves += [self._pair(src, dst) for src, dst in
                                zip((half.key, half.ray, half.value, half.hits), self.prev_half)]
            self.prev_reflection = None
            self._reflection_save = None
        except BaseException:
            self.release()
            raise

    def _own(self, obj):
        self._objects.append(obj)
        return obj

    def _pair(self, src: moderngl.Texture, dst: moderngl.Texture) -> tuple:
        """Framebuffers of one attachment each: what :meth:`save_trace` blits from ``src`` to ``dst``."""
        return self._own(self.ctx.framebuffer([src])), self._own(self.ctx.framebuffer([dst]))

    def reset(self) -> None:
        """The next frame traces every pixel (lights, shadows or the environment changed)."""
        self.valid = False
        self.chain_age = None

    def begin_camera(self, camera: Camera) -> None:
        """:meth:`begin` with this frame's camera: whether it stands where the history's stood."""
        self.begin()
        self.eye = tuple(float(c) for c in camera.eye)
        self.still = self.use_history and self.prev_eye is not None \
            and np.array_equal(np.asarray(camera.view_proj, np.float32), self.prev_view_proj) \
            and np.array_equal(np.asarray(camera.eye, np.float64), self.prev_eye)
        # a frame without history computes every value for its camera: as settled as a long still stretch
        self.still_count = self.still_count + 1 if self.still else 0 if self.use_history else 2 * self.period + 1

    # With the camera still since frame m + 1 (still_count = frame - m), every pixel traces afresh within
    # any `period` frames: from the end of frame m + period every trace target holds the value this camera
    # gives it (a ray depends on its own pixel alone), and from the end of frame m + 2 period every reflection
    # too (a resolve reads its neighbours' rays). Past those points the frames repeat themselves exactly.

    @property
    def settled(self) -> bool:
        """Every value of the last frame is the one this camera gives (still for more than 2 periods): the
        history copies (:meth:`save_trace`, :meth:`save_reflection`) would write what the history holds."""
        return self.still and self.still_count > 2 * self.period

    @property
    def shortcut(self) -> bool:
        """This frame is :attr:`settled` and takes its shortcut (:data:`SETTLED_SHORTCUT`): no level-0 pass (the
        last frame's pyramid, :meth:`settled_classes`), no keys written, the hit mask's mips kept."""
        return self.settled_shortcut and self.settled

    def chains_current(self) -> bool:
        """The reflection mip chains may be kept as they are this frame: the camera stands still, they were
        built fewer than ``period`` − 1 frames ago (the bound on staleness of every reused result), from
        trace targets that held this camera's values (built with the camera still for ``period`` frames or
        more). Else the caller builds them (:meth:`chains_built`)."""
        return self.still and self.chain_age is not None and self.chain_age + 1 < self.period \
            and self.chain_still >= self.period

    @property
    def keeps_targets(self) -> bool:
        """The traces leave their targets uncleared this frame: with a still camera every reused pixel's
        values there are last frame's, which the history holds too (saved after it, or settled), and which
        the copy would write (the fresh ones are written anew; the others were cleared or copied by the frames
        before, back to the last one that moved or had no history)."""
        return self.still

    def chains_built(self) -> None:
        self._chain_built = self.still_count

    def begin(self) -> None:
        """A frame starts (before the level-0 pass): it reuses only a history committed since the last
        reset; until this frame commits there is none (a frame that stops before its composite leaves none)."""
        self.use_history = self.valid
        self.valid = False

    @property
    def follow_now(self) -> int:
        """This frame's ``follow`` of the full-resolution classes (shaders/ssr/reuse.glsl, reuse_source): 0 with a
        still camera (the surface point's texel: every rule of a still camera as without it)."""
        return 0 if self.still else self.follow

    @property
    def follows(self) -> bool:
        """This frame's level-0 pass is the program whose results may follow the reflection (``FOLLOW`` 1): a
        history, and the camera moved (:attr:`follow_now`); else the program without that test (llvmpipe would
        run it under a lane mask on every pixel: a first frame and a still camera cost what they did)."""
        return self.use_history and self.follow_now > 0

    def level0_values(self, camera: Camera) -> dict:
        """The level-0 pass's reuse uniforms (``hiz_level0.frag``, ``REUSE`` 1), binding the keys and, where it
        :attr:`follows`, the history's ``ssr_hit`` and ``ray`` (units KEY_UNIT + 1, + 2)."""
        self.keys[1 - self.current].use(KEY_UNIT)
        self.nearest.use(KEY_UNIT)
        follow = {}
        if self.follows:
            for unit, texture in ((KEY_UNIT + 1, self.prev_targets[1]), (KEY_UNIT + 2, self.prev_targets[2])):
                texture.use(unit)
                self.nearest.use(unit)
            follow = {"u_prev_hit": KEY_UNIT + 1, "u_prev_ray_length": KEY_UNIT + 2,
                      "u_reuse_follow": self.follow_now,
                      "u_reuse_follow_classes": sum(1 << classes.RAY_CLASSES.index(c) + 1 for c in self.follow_classes),
                      "u_reuse_px": self.reuse_px, "u_view_proj": gl_bytes(np.asarray(camera.view_proj, np.float32))}
        eyes = np.zeros((EYES, 3), np.float32)
        if self.eyes:
            eyes[:len(self.eyes)] = np.array(self.eyes, np.float32)
        return {**follow, "u_prev_key": KEY_UNIT, "u_eyes": eyes,
                "u_has_history": int(self.use_history), "u_period": self.period,
                "u_key_gap": self.frame - 1 - self.keys_frame if self.use_history else 0,
                "u_phase": self.frame % self.period, "u_phase_shift": self.phase_shift,
                "u_half_phase_shift": self.half_phase_shift, "u_reuse_turn": self.turn,
                "u_eye": self.eye, "u_prev_view_proj": gl_bytes(self.prev_view_proj)}

    def level0_key(self) -> moderngl.Texture:
        """The key the level-0 pass writes this frame (one of the pair)."""
        return self.keys[self.current]

    def settled_classes(self) -> None:
        """A :attr:`shortcut` frame's class buffer and mirror flag, in place of the level-0 pass (whose pyramid,
        the last frame's, is this frame's): ``shaders/ssr/reuse_classes.frag``."""
        ctx = self.ctx
        self.pixel_classes.reset_flags()
        self.pixel_classes.flags.bind_to_storage_buffer(0)
        self.keys[1 - self.current].use(KEY_UNIT)  # the last written: a settled frame writes none
        self.nearest.use(KEY_UNIT)
        set_uniforms(self.classes_program, {"u_prev_key": KEY_UNIT, "u_period": self.period,
                                            "u_phase": self.frame % self.period, "u_phase_shift": self.phase_shift,
                                            "u_half_phase_shift": self.half_phase_shift})
        ctx.enable_only(moderngl.DEPTH_TEST)
        ctx.depth_func = "1"
        self._classes_fbo.depth_mask = True
        self._classes_fbo.use()
        self.classes_vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.enable_only(moderngl.NOTHING)
        self.nearest.clear(KEY_UNIT)

    def level0_done(self) -> None:
        """After the level-0 pass: the key unit's sampler unbound (and the history's)."""
        for unit in (KEY_UNIT, KEY_UNIT + 1, KEY_UNIT + 2):
            self.nearest.clear(unit)

    def copy_full(self, position: moderngl.Texture) -> None:
        """The reused pixels' full-resolution targets from the history (after the trace cleared them; with a
        still camera the trace keeps them as they are, the history's values: nothing to copy)."""
        if not self.use_history or self.still:
            return
        position.use(0)
        for unit, texture in enumerate(self.prev_targets, start=1):
            texture.use(unit)
        names = ("u_prev_ssr", "u_prev_hit", "u_prev_ray_length", "u_prev_sample_ray", "u_prev_sample_value")
        values = {"u_position": 0, "u_prev_view_proj": gl_bytes(self.prev_view_proj), "u_eye": self.eye,
                  **{name: unit for unit, name in enumerate(names[:len(self.prev_targets)], start=1)}}
        keys_unit = 1 + len(self.prev_targets)
        self.keys[self.current].use(keys_unit)
        self.nearest.use(keys_unit)
        set_uniforms(self.copy_program, {**values, "u_reuse_keys": keys_unit, "u_reuse_follow": self.follow_now})
        classes.draw_class(self.ctx, self.trace_fbo, self.copy_vao, classes.REUSED[classes.HALF], "<")
        self.nearest.clear(keys_unit)

    def copy_half(self, position: moderngl.Texture) -> None:
        """The reused half-resolution texels' targets from the history (after the half trace; before its
        hit mask's mips; nothing with a still camera, as :meth:`copy_full`)."""
        if not self.use_history or self.half is None or self.still:
            return
        half = self.half
        position.use(0)
        self.pixel_classes.depth.use(1)
        self.pixel_classes.tiles.use(2)
        for unit, texture in enumerate(self.prev_half, start=3):
            texture.use(unit)
            self.nearest.use(unit)
        half.bind_images()
        set_uniforms(self.half_program, {"u_position": 0, "u_classes": 1, "u_half_tiles": 2, "u_prev_key": 3,
                                         "u_prev_ray": 4, "u_prev_value": 5, "u_prev_hits": 6,
                                         "u_prev_view_proj": gl_bytes(self.prev_view_proj)})
        classes.draw_class(self.ctx, half.fbo, self.half_vao, classes.REUSED[classes.HALF], "==")
        for unit in range(3, 3 + len(self.prev_half)):
            self.nearest.clear(unit)

    def save_trace(self) -> None:
        """This frame's trace targets (full and half resolution; ``ray`` after the composite, by
        :meth:`save_reflection`) into the history (nothing once :attr:`settled`: they are the history's values
        already)."""
        if self.settled:
            return
        for src, dst in self._saves:
            self.ctx.copy_framebuffer(dst, src)

    #: texture units composite_values binds
    COMPOSITE_UNITS = 4

    def composite_values(self, unit: int) -> dict:
        """The composite's reused-pixel program's uniforms, its history reflection bound to ``unit`` (read
        bilinearly unless the camera stands still: :attr:`still`, decided by :meth:`begin_camera`) and the
        history's ``ray`` to ``unit`` + 1, this frame's keys to ``unit`` + 2 (reuse_source's) and the history's to
        ``unit`` + 3 (the bilinear read's surface test; both unbound again by :meth:`composite_done`)."""
        self.prev_reflection.use(unit)
        self.prev_targets[2].use(unit + 1)
        self.keys[self.current].use(unit + 2)
        self.keys[1 - self.current].use(unit + 3)
        for key_unit in (unit + 2, unit + 3):
            self.nearest.use(key_unit)
        self._composite_keys_units = (unit + 2, unit + 3)
        return {"u_prev_reflection": unit, "u_prev_ray_length": unit + 1, "u_reuse_keys": unit + 2,
                "u_prev_keys": unit + 3,
                "u_prev_view_proj": gl_bytes(self.prev_view_proj), "u_reuse_follow": self.follow_now,
                "u_reuse_bilinear": int(self.bilinear and not self.still)}

    def composite_done(self) -> None:
        """After the composite's draws: the keys' units' sampler unbound."""
        for unit in self._composite_keys_units:
            self.nearest.clear(unit)

    def use_reflection(self, reflection: moderngl.Texture) -> None:
        """The composite's ``reflection`` target, whose history the reused pixels read (its construction)."""
        if self.prev_reflection is None:
            self.prev_reflection = self._own(_like(self.ctx, reflection))
            self._reflection_save = self._pair(reflection, self.prev_reflection)

    def save_reflection(self) -> None:
        """This frame's reflection and ray length into the history (after the composite; as :meth:`save_trace`)."""
        if self.settled:
            return
        for src, dst in (self._reflection_save, self._ray_save):
            self.ctx.copy_framebuffer(dst, src)

    def commit(self, camera: Camera) -> None:
        """The frame is complete: its targets, reflection and keys are the next frame's history."""
        self.prev_view_proj = np.array(camera.view_proj, np.float32)
        self.prev_eye = np.array(camera.eye, np.float64)
        self.eyes = [self.prev_eye.astype(np.float32)] + self.eyes[:EYES - 1]
        if self._chain_built is not None:
            self.chain_age, self.chain_still = 0, self._chain_built
        elif self.chain_age is not None:
            self.chain_age += 1
        self._chain_built = None
        if not self.shortcut:  # it wrote its keys (else the last ones written stay the next frame's)
            self.keys_frame = self.frame
            self.current = 1 - self.current
        self.frame += 1
        self.valid = True

    def release(self) -> None:
        for obj in reversed(self._objects):
            if isinstance(obj, moderngl.Framebuffer):
                stencil.release_framebuffer(self.ctx, obj)
            else:
                obj.release()
        self._objects = []
