"""The one module with raw OpenGL calls: stencil state, the depth-stencil attachment, mirrored wrap,
framebuffers of a texture larger than the others.

moderngl (5.x) has no stencil state, no depth clamp, no DEPTH24_STENCIL8
textures, no GL_MIRRORED_REPEAT (its textures only repeat or clamp) and no
framebuffer attachments of different sizes; this module adds exactly those,
with PyOpenGL, and nothing else.

How the attachment reaches moderngl: :class:`DepthStencil` creates a
``GL_DEPTH24_STENCIL8`` texture with ``glTexStorage2D`` and
:func:`framebuffer` builds an ordinary moderngl framebuffer from the colour
textures, then attaches that texture to its ``GL_DEPTH_STENCIL_ATTACHMENT``
(raw ``glFramebufferTexture2D``) and sets the framebuffer's ``depth_mask``
(moderngl clears and writes depth only for framebuffers it believes have a
depth attachment). moderngl only ever binds the framebuffer by name, so the
extra attachment is invisible to it but fully used by GL. The depth can be
sampled through :meth:`DepthStencil.depth_texture`, a moderngl wrapper
(``external_texture``) around the same GL name (DEPTH_STENCIL_TEXTURE_MODE
stays DEPTH_COMPONENT). Checked on Mesa llvmpipe 22.3 (EGL) and specified
by core GL 4.5, so it works the same on a real GPU.

PyOpenGL and the EGL context: PyOpenGL resolves GL entry points through a
"platform" chosen once, when ``OpenGL`` is first imported. Its default on
Linux is GLX, whose ``glXGetProcAddress`` returns NULL for GL 4.x functions
when the current context is an EGL one (``glTexStorage2D`` raised
NullFunctionError on llvmpipe). So, before importing OpenGL, this module sets
``PYOPENGL_PLATFORM=egl`` -- only if the user did not set it and only if
nothing imported OpenGL earlier (then the choice is no longer ours; a call
that finds a NULL entry point raises a PenumbraError saying so). With
libglvnd the EGL platform's entry points dispatch to whatever context is
current, GLX windows included. Every call acts on the *current* context:
the moderngl context passed in must be current in this thread (moderngl
makes a context current when it creates it; use ``with ctx:`` to switch).

State set here is not tracked by moderngl; every pass that enables stencil
testing or depth clamp disables it again before returning. PyOpenGL checks
glGetError after each call, so an error left pending by an earlier moderngl
call is reported by the next call here (one source of such errors, moderngl
re-binding a deleted framebuffer, is avoided by :func:`release_framebuffer`).
"""

from __future__ import annotations

import os
import sys

if "OpenGL" not in sys.modules:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import moderngl  # noqa: E402
import numpy as np  # noqa: E402
from OpenGL import GL  # noqa: E402
from OpenGL import error as _gl_error  # noqa: E402

from runtime.errors import PenumbraError  # noqa: E402

_FACES = {"front": GL.GL_FRONT, "back": GL.GL_BACK, "both": GL.GL_FRONT_AND_BACK}
_FUNCS = {
    "never": GL.GL_NEVER,
    "always": GL.GL_ALWAYS,
    "equal": GL.GL_EQUAL,
    "notequal": GL.GL_NOTEQUAL,
    "less": GL.GL_LESS,
    "lequal": GL.GL_LEQUAL,
    "greater": GL.GL_GREATER,
    "gequal": GL.GL_GEQUAL,
}
_OPS = {
    "keep": GL.GL_KEEP,
    "zero": GL.GL_ZERO,
    "replace": GL.GL_REPLACE,
    "incr": GL.GL_INCR,
    "decr": GL.GL_DECR,
    "incr_wrap": GL.GL_INCR_WRAP,
    "decr_wrap": GL.GL_DECR_WRAP,
    "invert": GL.GL_INVERT,
}


def _call(fn, *args):
    try:
        return fn(*args)
    except _gl_error.NullFunctionError as exc:
        platform = os.environ.get("PYOPENGL_PLATFORM", "PyOpenGL's default")
        raise PenumbraError(
            f"PyOpenGL cannot reach {fn.__name__} (platform {platform}); OpenGL was imported "
            "before runtime.gl.stencil with a platform that does not match the context: "
            "set PYOPENGL_PLATFORM=egl for headless contexts"
        ) from exc


class DepthStencil:
    """A ``GL_DEPTH24_STENCIL8`` texture of ``size`` = (W, H) pixels.

    Depth is window-space [0, 1] (1 = cleared / infinitely far); stencil is
    8-bit unsigned. Owns its GL name; :meth:`release` deletes it.
    """

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int]):
        self.ctx = ctx
        self.size = (int(size[0]), int(size[1]))
        self.glo = int(_call(GL.glGenTextures, 1))
        GL.glBindTexture(GL.GL_TEXTURE_2D, self.glo)
        GL.glTexStorage2D(GL.GL_TEXTURE_2D, 1, GL.GL_DEPTH24_STENCIL8, *self.size)
        for pname, value in (
            (GL.GL_TEXTURE_MIN_FILTER, GL.GL_NEAREST),
            (GL.GL_TEXTURE_MAG_FILTER, GL.GL_NEAREST),
            (GL.GL_TEXTURE_WRAP_S, GL.GL_CLAMP_TO_EDGE),
            (GL.GL_TEXTURE_WRAP_T, GL.GL_CLAMP_TO_EDGE),
        ):
            GL.glTexParameteri(GL.GL_TEXTURE_2D, pname, value)
        GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
        self._depth_view: moderngl.Texture | None = None

    def depth_texture(self) -> moderngl.Texture:
        """A moderngl Texture for sampling the depth (float [0, 1]); owned by this object."""
        if self._depth_view is None:
            view = self.ctx.external_texture(self.glo, self.size, 1, 0, "f4")
            view.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._depth_view = view
        return self._depth_view

    def release(self) -> None:
        if self.glo:
            if self._depth_view is not None:
                self._depth_view.release()  # drops the wrapper only; the name is ours
                self._depth_view = None
            GL.glDeleteTextures(1, [self.glo])
            self.glo = 0


def _check_complete(fbo: moderngl.Framebuffer, what: str) -> None:
    """Release ``fbo`` and raise PenumbraError naming ``what`` unless GL reports it complete."""
    status = GL.glCheckNamedFramebufferStatus(fbo.glo, GL.GL_FRAMEBUFFER)
    if status != GL.GL_FRAMEBUFFER_COMPLETE:
        fbo.release()
        raise PenumbraError(f"framebuffer with {what} is incomplete (status 0x{int(status):04x})")


def framebuffer(
    ctx: moderngl.Context,
    color_attachments: list[moderngl.Texture],
    depth_stencil: DepthStencil,
) -> moderngl.Framebuffer:
    """A moderngl framebuffer of the colour textures plus ``depth_stencil`` as DEPTH_STENCIL.

    The caller releases the framebuffer (the textures stay theirs).
    Raises PenumbraError if GL reports the framebuffer incomplete.
    """
    fbo = ctx.framebuffer(color_attachments=list(color_attachments))
    _call(
        GL.glNamedFramebufferTexture, fbo.glo, GL.GL_DEPTH_STENCIL_ATTACHMENT, depth_stencil.glo, 0
    )
    _check_complete(fbo, "a DEPTH24_STENCIL8 attachment")
    fbo.depth_mask = True
    return fbo


def framebuffer_with_larger(ctx: moderngl.Context, color_attachments: list, depth_attachment,
                            larger: moderngl.Texture) -> moderngl.Framebuffer:
    """A moderngl framebuffer of ``color_attachments`` and ``depth_attachment`` (one size: the framebuffer's and
    its viewport) plus, as the last colour attachment, level 0 of ``larger`` (a texture at least that large,
    e.g. a padded one: the draws write its first rows and columns only). moderngl takes attachments of one size
    only, so it is built with a placeholder of that size in ``larger``'s place, re-pointed at ``larger``
    (raw ``glNamedFramebufferTexture``; moderngl's draw buffers stay as they are) and released. The caller
    releases the framebuffer. Raises PenumbraError if GL reports it incomplete."""
    size = depth_attachment.size if depth_attachment is not None else color_attachments[0].size
    placeholder = ctx.texture(size, larger.components, dtype=larger.dtype)
    try:
        fbo = ctx.framebuffer(color_attachments=list(color_attachments) + [placeholder],
                              depth_attachment=depth_attachment)
        _call(GL.glNamedFramebufferTexture, fbo.glo, GL.GL_COLOR_ATTACHMENT0 + len(color_attachments),
              larger.glo, 0)
    finally:
        placeholder.release()
    _check_complete(fbo, "a larger attachment")
    return fbo


def release_framebuffer(ctx: moderngl.Context, fbo: moderngl.Framebuffer | None) -> None:
    """Release ``fbo``; if moderngl has it bound, bind framebuffer 0 first.

    moderngl remembers the bound framebuffer and re-binds that name after
    creating the next one; a deleted name there makes glBindFramebuffer fail
    (GL_INVALID_OPERATION, seen on llvmpipe).
    """
    if fbo is None:
        return
    if ctx.fbo is fbo:
        ctx.detect_framebuffer(0).use()
    fbo.release()


def set_stencil_test(enabled: bool) -> None:
    """glEnable/glDisable(GL_STENCIL_TEST)."""
    (_call(GL.glEnable, GL.GL_STENCIL_TEST) if enabled else _call(GL.glDisable, GL.GL_STENCIL_TEST))


def set_depth_clamp(enabled: bool) -> None:
    """glEnable/glDisable(GL_DEPTH_CLAMP): no near/far clipping, depth clamped to [0, 1]."""
    (_call(GL.glEnable, GL.GL_DEPTH_CLAMP) if enabled else _call(GL.glDisable, GL.GL_DEPTH_CLAMP))


def stencil_func(face: str, func: str, ref: int = 0, mask: int = 0xFF) -> None:
    """glStencilFuncSeparate; face in front|back|both, func in never|always|equal|notequal|less|..."""
    _call(GL.glStencilFuncSeparate, _FACES[face], _FUNCS[func], int(ref), int(mask))


def stencil_op(face: str, stencil_fail: str, depth_fail: str, depth_pass: str) -> None:
    """glStencilOpSeparate; ops in keep|zero|replace|incr|decr|incr_wrap|decr_wrap|invert."""
    _call(GL.glStencilOpSeparate, _FACES[face], _OPS[stencil_fail], _OPS[depth_fail], _OPS[depth_pass])


def stencil_write_mask(mask: int = 0xFF) -> None:
    """glStencilMask (both faces)."""
    _call(GL.glStencilMask, int(mask))


def zfail_two_sided() -> None:
    """The z-fail counting state for one draw: back faces INCR_WRAP, front DECR_WRAP, on depth fail.

    Stencil test enabled, always passing, all 8 bits written. Colour/depth
    writes and the depth test itself are the caller's (moderngl) business.
    """
    set_stencil_test(True)
    stencil_func("both", "always", 0, 0xFF)
    stencil_op("back", "keep", "incr_wrap", "keep")
    stencil_op("front", "keep", "decr_wrap", "keep")
    stencil_write_mask(0xFF)


def draw_split_by_stencil(draw) -> None:
    """Call ``draw(0)`` for the pixels whose stencil is 0 and ``draw(1)`` for the rest.

    A full-screen resolve drawn this way writes every pixel exactly once and
    leaves the stencil untouched; the stencil test is off again afterwards.
    """
    set_stencil_test(True)
    stencil_op("both", "keep", "keep", "keep")
    stencil_write_mask(0x00)
    try:
        for flag, func in ((0, "equal"), (1, "notequal")):
            stencil_func("both", func, 0, 0xFF)
            draw(flag)
    finally:
        stencil_write_mask(0xFF)
        set_stencil_test(False)


def clear_stencil(fbo: moderngl.Framebuffer, value: int = 0) -> None:
    """Set every stencil value of ``fbo`` to ``value`` (all 8 bits; ignores scissor state)."""
    stencil_write_mask(0xFF)
    scissor = GL.glIsEnabled(GL.GL_SCISSOR_TEST)
    GL.glDisable(GL.GL_SCISSOR_TEST)
    _call(GL.glClearNamedFramebufferiv, fbo.glo, GL.GL_STENCIL, 0, np.array([value], dtype=np.int32))
    if scissor:
        GL.glEnable(GL.GL_SCISSOR_TEST)


def _read_pixels(glo: int, size: tuple[int, int], fmt, gltype, dtype, components: int = 1,
                 read_buffer=None) -> np.ndarray:
    w, h = size
    previous = GL.glGetIntegerv(GL.GL_READ_FRAMEBUFFER_BINDING)
    alignment = GL.glGetIntegerv(GL.GL_PACK_ALIGNMENT)
    try:
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, glo)
        if read_buffer is not None:
            GL.glReadBuffer(read_buffer)
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        data = _call(GL.glReadPixels, 0, 0, w, h, fmt, gltype)
    finally:
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, int(np.asarray(alignment).ravel()[0]))
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, int(np.asarray(previous).ravel()[0]))
    shape = (h, w) if components == 1 else (h, w, components)
    return np.frombuffer(bytes(data), dtype=dtype).reshape(shape)[::-1].copy()


def _read(fbo: moderngl.Framebuffer, fmt, gltype, dtype) -> np.ndarray:
    return _read_pixels(fbo.glo, fbo.size, fmt, gltype, dtype)


def read_window(size: tuple[int, int]) -> np.ndarray:
    """(H, W, 3) uint8 of the window's back buffer, top row first (moderngl's screen
    read selects a colour attachment the default framebuffer lacks)."""
    return _read_pixels(0, size, GL.GL_RGB, GL.GL_UNSIGNED_BYTE, np.uint8, 3, GL.GL_BACK)


def read_stencil(fbo: moderngl.Framebuffer) -> np.ndarray:
    """(H, W) uint8 stencil values of ``fbo``, top row first."""
    return _read(fbo, GL.GL_STENCIL_INDEX, GL.GL_UNSIGNED_BYTE, np.uint8)


def read_depth(fbo: moderngl.Framebuffer) -> np.ndarray:
    """(H, W) float32 window-space depth [0, 1] of ``fbo``, top row first."""
    return _read(fbo, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT, np.float32)


#: Texture wrap modes (penumbra_core.records.WRAP_MODES) → the GL enums.
_WRAPS = {"repeat": GL.GL_REPEAT, "mirrored_repeat": GL.GL_MIRRORED_REPEAT, "clamp_to_edge": GL.GL_CLAMP_TO_EDGE}


def set_texture_wrap(texture: moderngl.Texture, wrap_s: str, wrap_t: str) -> None:
    """Set a 2D texture's GL_TEXTURE_WRAP_S / _T to ``repeat``, ``mirrored_repeat`` or ``clamp_to_edge``.

    ``repeat`` and ``clamp_to_edge`` go through moderngl (``repeat_x`` / ``repeat_y``), so its view of the
    texture stays right; ``mirrored_repeat``, which moderngl cannot set, through ``glTextureParameteri`` on
    the texture's GL name (no binding changes). The texture's context must be current.
    """
    for axis, mode, pname in (("x", wrap_s, GL.GL_TEXTURE_WRAP_S), ("y", wrap_t, GL.GL_TEXTURE_WRAP_T)):
        if mode not in _WRAPS:
            raise PenumbraError(f"unknown texture wrap mode {mode!r} (known: {', '.join(_WRAPS)})")
        if mode == "mirrored_repeat":
            _call(GL.glTextureParameteri, texture.glo, pname, GL.GL_MIRRORED_REPEAT)
        else:
            setattr(texture, f"repeat_{axis}", mode == "repeat")
