"""Creating the OpenGL context and checking that the driver can run every pass.

Penumbra needs OpenGL 4.5 core. Of what the passes use, geometry shaders
(shadow volumes, wedges), depth clamp (shadow volumes), shader storage buffers
and atomics (the irregular z-buffer) are all core in 4.5; the check also asks
for the implementation limits the passes rely on, because a few of them (SSBOs
in the fragment stage, geometry output size) may legally be small.

:func:`check_driver` is a pure function of a :class:`DriverInfo` so a test can
simulate an old or limited driver without one.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import moderngl

from runtime.errors import PenumbraError

REQUIRED_VERSION = (4, 5)

# Implementation limits the passes need: name -> (minimum, what needs it).
REQUIRED_LIMITS: dict[str, tuple[int, str]] = {
    "GL_MAX_GEOMETRY_OUTPUT_VERTICES": (18, "geometry shaders (shadow volumes emit 18 vertices)"),
    "GL_MAX_COLOR_ATTACHMENTS": (4, "a 4-target G-buffer"),
    "GL_MAX_DRAW_BUFFERS": (4, "a 4-target G-buffer"),
    "GL_MAX_FRAGMENT_SHADER_STORAGE_BLOCKS": (2, "shader storage buffers in fragment shaders (irregular z-buffer)"),
    "GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS": (4, "shader storage buffers (irregular z-buffer)"),
}

_CORE_PROFILE_BIT = 0x1  # GL_CONTEXT_CORE_PROFILE_BIT


@dataclass(frozen=True)
class DriverInfo:
    """What the driver reports, reduced to what :func:`check_driver` looks at.

    version: (major, minor); profile_mask: GL_CONTEXT_PROFILE_MASK;
    limits: GL_MAX_* name -> value (missing names count as 0).
    """

    version: tuple[int, int]
    renderer: str = "unknown renderer"
    version_string: str = ""
    profile_mask: int = _CORE_PROFILE_BIT
    limits: Mapping[str, int] = field(default_factory=dict)

    @classmethod
    def from_context(cls, ctx: moderngl.Context) -> DriverInfo:
        info = ctx.info
        code = int(ctx.version_code)
        limits = {}
        for name in REQUIRED_LIMITS:
            value = info.get(name, 0)
            limits[name] = int(value[0] if isinstance(value, tuple) else value)
        return cls(
            version=(code // 100, (code // 10) % 10),
            renderer=str(info.get("GL_RENDERER", "unknown renderer")),
            version_string=str(info.get("GL_VERSION", "")),
            profile_mask=int(info.get("GL_CONTEXT_PROFILE_MASK", 0) or 0),
            limits=limits,
        )


def check_driver(driver: DriverInfo) -> None:
    """Raise one :class:`PenumbraError` naming everything the driver lacks; else return None."""
    offered = f"{driver.version[0]}.{driver.version[1]}"
    where = driver.renderer + (f", {driver.version_string}" if driver.version_string else "")
    if tuple(driver.version) < REQUIRED_VERSION:
        raise PenumbraError(
            f"OpenGL {REQUIRED_VERSION[0]}.{REQUIRED_VERSION[1]} core is required; "
            f"the driver offers {offered} ({where})"
        )
    missing = []
    if not driver.profile_mask & _CORE_PROFILE_BIT:
        missing.append("a core profile context")
    for name, (minimum, purpose) in REQUIRED_LIMITS.items():
        value = int(driver.limits.get(name, 0))
        if value < minimum:
            missing.append(f"{purpose}: {name} is {value}, at least {minimum} needed")
    if missing:
        raise PenumbraError(
            f"the OpenGL driver ({where}) lacks what Penumbra needs: " + "; ".join(missing)
        )


def create_context(headless: bool = True) -> moderngl.Context:
    """A current OpenGL 4.5 core context, checked with :func:`check_driver`.

    headless=True: an EGL standalone context (no window, no display; Mesa's
    llvmpipe works). The windowed context (glfw) is created by the demo and
    passed through :func:`check_context`. Raises :class:`PenumbraError`.
    """
    if not headless:
        raise PenumbraError("a window context is created by the demo; create_context supports headless=True only")
    try:
        ctx = moderngl.create_context(standalone=True, backend="egl", require=450)
    except Exception as exc_450:  # moderngl/glcontext raise plain Exception subclasses
        # Ask for any context to learn what the driver does offer, for the message.
        try:
            probe = moderngl.create_context(standalone=True, backend="egl")
        except Exception as exc_any:
            raise PenumbraError(
                f"cannot create a headless EGL OpenGL context ({str(exc_any).splitlines()[0]}); "
                "is Mesa's libEGL installed?"
            ) from exc_any
        try:
            driver = DriverInfo.from_context(probe)
        finally:
            probe.release()
        check_driver(driver)  # raises for an old driver
        raise PenumbraError(
            f"cannot create an OpenGL 4.5 core context: {str(exc_450).splitlines()[0]}"
        ) from exc_450
    try:
        check_context(ctx)
    except PenumbraError:
        ctx.release()
        raise
    return ctx


def check_context(ctx: moderngl.Context) -> None:
    """Check an existing context (e.g. the demo's window) with :func:`check_driver`."""
    check_driver(DriverInfo.from_context(ctx))
