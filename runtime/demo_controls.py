"""What the demo window's keys do, apart from the window: a small state machine the tests drive.

:class:`DemoControls` holds what the user steers — each light's shadow method,
the selected light and its position, reflections, image based lighting,
bloom, the four-textures view, the overlay — and :meth:`DemoControls.press`
applies one key by name (``"M"``, ``"F4"``, ``"3"``, …). A change that needs a
new frame (SSR or IBL on/off, the environment specular's method) sets ``rebuild``; another shadow method lists the
light in ``methods_changed`` (the window calls
:meth:`runtime.renderer.Renderer.set_shadow_method`, which rebuilds that light's
pass only); one the current frame can take (a moved light, its intensity or
radius, bloom strength, exposure) sets ``lights_moved`` or is read by the
window loop each frame. Key bindings (docs/aovs.md, "The
demo"):

| key | action |
|---|---|
| 1–9 | jump to the named views |
| O | orbit on/off |
| L | select the next light |
| M | next shadow method for the selected light |
| arrows, Page Up / Page Down | move the selected light (x / z, y) |
| R | screen-space reflections on/off |
| I | image based lighting on/off |
| G | environment specular: split sum ↔ filtered importance sampling |
| B | bloom on/off |
| F4 | the four-textures debug view |
| H | the overlay (runtime/overlay.py): methods, lights, toggles, frame and pass times |
| P | screenshot (PNG; with the overlay's "+ EXR AOVs", the AOVs too) |
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from penumbra_core.render_settings import IBLSpecularSettings, SSRSettings
from runtime.passes.bloom import DEFAULT_STRENGTH
from runtime.scene import SHADOW_METHODS, Light, Scene

LIGHT_SPEED = 1.0  # metres per second while an arrow key is held
SUN_TURN = 0.5  # a directional light's direction changes by this much per metre a positional light would move


def edit_lights(scene: Scene, *, positions: dict | None = None, intensities: dict | None = None,
                radii: dict | None = None) -> Scene:
    """A copy of ``scene`` with lights moved (name -> (x, y, z)), their intensity or radius changed
    (name -> value): the command-line ``--light``, ``--light-intensity`` and ``--light-radius``.
    An unknown light, or radius 0 for a sphere light, is a one-line :class:`PenumbraError`."""
    from runtime.errors import PenumbraError

    names = [light.name for light in scene.lights]
    lights = {light.name: light for light in scene.lights}
    for option, field_name, edits in (("--light", "position", positions), ("--light-intensity", "intensity", intensities),
                                      ("--light-radius", "radius", radii)):
        for name, value in (edits or {}).items():
            shown = ",".join(f"{v:g}" for v in value) if field_name == "position" else f"{value:g}"
            if name not in lights:
                raise PenumbraError(f"{option} {name}={shown}: no light named {name!r} "
                                    f"(lights: {', '.join(names) or 'none'})")
            if field_name in ("position", "radius") and lights[name].is_directional:
                raise PenumbraError(f"{option} {name}={shown}: {name!r} is a directional light, which has no "
                                    f"{field_name} (its direction and angular_radius are set in the manifest)")
            if field_name == "radius" and lights[name].type == "sphere" and value <= 0.0:
                raise PenumbraError(f"{option} {name}={shown}: a sphere light needs radius > 0")
            value = tuple(float(v) for v in value) if field_name == "position" else float(value)
            lights[name] = dataclasses.replace(lights[name], **{field_name: value})
    return dataclasses.replace(scene, lights=[lights[name] for name in names])


@dataclass
class DemoControls:
    """The steerable state of the demo; see the module docstring for the keys."""

    scene: Scene
    methods: dict[str, str]
    ssr: SSRSettings
    ibl: bool = True
    ibl_specular: IBLSpecularSettings = IBLSpecularSettings()
    bloom: bool = True
    debug4: bool = False
    overlay: bool = True
    orbit: bool = False
    selected: int = 0
    rebuild: bool = False
    lights_moved: bool = False
    methods_changed: list[str] = field(default_factory=list)
    exposure: float = 1.0
    screenshot_requested: bool = False
    screenshot_aovs: bool = False  # the screenshot also writes the EXR AOVs (the overlay's checkbox)
    view_requested: int | None = None
    messages: list[str] = field(default_factory=list)
    changed_lights: set[int] = field(default_factory=set)

    @classmethod
    def for_scene(cls, scene: Scene, shadows: dict[str, str] | None = None, ssr: SSRSettings | None = None,
                  debug4: bool = False, *, ibl: bool = True, bloom: bool = True, exposure: float = 1.0,
                  overlay: bool = True, ibl_specular: IBLSpecularSettings | None = None) -> "DemoControls":
        methods = {light.name: (shadows or {}).get(light.name, light.shadow) for light in scene.lights}
        return cls(scene=dataclasses.replace(scene, lights=list(scene.lights)), methods=methods,
                   ssr=ssr if ssr is not None else scene.render.ssr, debug4=debug4, ibl=bool(ibl),
                   ibl_specular=ibl_specular if ibl_specular is not None else scene.render.ibl,
                   bloom=bool(bloom), exposure=float(exposure), overlay=bool(overlay))

    @property
    def selected_light(self) -> Light | None:
        return self.scene.lights[self.selected] if self.scene.lights else None

    @property
    def bloom_strength(self) -> float:
        return DEFAULT_STRENGTH if self.bloom else 0.0

    def _say(self, text: str) -> None:
        self.messages.append(text)

    def press(self, key: str) -> None:
        """Apply one key press (a name as in the module docstring's table)."""
        light = self.selected_light
        if key.isdigit() and key != "0":
            index = int(key) - 1
            if index < len(self.scene.views):
                self.view_requested, self.orbit = index, False
        elif key == "O":
            self.orbit = not self.orbit
        elif key == "L" and light is not None:
            self.selected = (self.selected + 1) % len(self.scene.lights)
            self._say(f"selected light {self.selected_light.name!r} ({self.methods[self.selected_light.name]})")
        elif key == "M" and light is not None:
            current = self.methods[light.name]
            self.set_method(light.name, SHADOW_METHODS[(SHADOW_METHODS.index(current) + 1) % len(SHADOW_METHODS)])
        elif key == "R":
            self.ssr = dataclasses.replace(self.ssr, enabled=not self.ssr.enabled)
            self.rebuild = True
            self._say(f"screen-space reflections {'on' if self.ssr.enabled else 'off'}")
        elif key == "I":
            self.ibl, self.rebuild = not self.ibl, True
            self._say(f"image based lighting {'on' if self.ibl else 'off'}")
        elif key == "G":
            self.ibl_specular, self.rebuild = self.ibl_specular.toggled(), True
            self._say(f"environment specular: {self.ibl_specular.label()}")
        elif key == "B":
            self.bloom = not self.bloom
            self._say(f"bloom {'on' if self.bloom else 'off'}")
        elif key == "F4":
            self.debug4 = not self.debug4
        elif key == "H":
            self.overlay = not self.overlay
        elif key == "P":
            self.screenshot_requested = True

    def set_ibl_samples(self, samples: int) -> None:
        """Importance-sample the environment specular with ``samples`` per pixel (the overlay's slider)."""
        if samples != self.ibl_specular.samples:
            self.ibl_specular = self.ibl_specular.overridden(samples=samples)
            self.rebuild = True

    def set_method(self, light_name: str, method: str) -> None:
        """Draw ``light_name``'s shadow with ``method`` (the M key, the overlay's combo)."""
        if self.methods[light_name] == method:
            return
        self.methods[light_name] = method
        if light_name not in self.methods_changed:
            self.methods_changed.append(light_name)
        self._say(f"light {light_name!r}: shadow method {method}")

    def update_light(self, index: int, **fields) -> None:
        """Change fields of light ``index`` (the overlay's sliders: ``position``, ``direction``, ``intensity``,
        ``radius``, ``angular_radius``, cones); a direction is normalised."""
        light = self.scene.lights[index]
        changed = dataclasses.replace(light, **fields).normalized()
        if changed != light:
            self.scene.lights[index] = changed
            self.changed_lights.add(index)
            self.lights_moved = True

    def move_selected_light(self, dx: float, dy: float, dz: float) -> None:
        """Move the selected light by (dx, dy, dz) metres (held arrow / page keys, times the frame time).

        A directional light has no position: its direction turns instead, by (dx, dy, dz) × :data:`SUN_TURN`
        added to it before normalising (the arrows swing the sun across the sky)."""
        light = self.selected_light
        if light is None or (dx, dy, dz) == (0.0, 0.0, 0.0):
            return
        if light.is_directional:
            turned = tuple(c + SUN_TURN * d for c, d in zip(light.direction, (dx, dy, dz)))
            if all(c == 0.0 for c in turned):
                return
            moved = dataclasses.replace(light, direction=turned).normalized()
        else:
            moved = dataclasses.replace(light, position=tuple(p + d for p, d in zip(light.position, (dx, dy, dz))))
        self.scene.lights[self.selected] = moved
        self.changed_lights.add(self.selected)
        self.lights_moved = True

    def status_line(self, frame_ms: float | None = None, pass_ms: dict[str, float] | None = None,
                    top: int = 4, still: tuple[int, int] | None = None) -> str:
        """One line for the overlay / title: frame time, the slowest passes, each light's method, toggles;
        ``still``: (frames averaged, most) of the renderer's still image (``Renderer.still_progress``)."""
        parts = []
        if frame_ms is not None:
            parts.append(f"{frame_ms:.1f} ms ({1000.0 / max(frame_ms, 1e-6):.0f} fps)")
        if pass_ms:
            slowest = sorted(pass_ms.items(), key=lambda item: -item[1])[:top]
            parts.append(", ".join(f"{name} {ms:.1f}" for name, ms in slowest))
        lights = []
        for index, light in enumerate(self.scene.lights):
            mark = "*" if index == self.selected else ""
            lights.append(f"{mark}{light.name}={self.methods[light.name]}")
        parts.append(" ".join(lights))
        averaged = f" ({still[0]}/{still[1]} frames)" if self.ssr.enabled and still and still[1] > 1 else ""
        parts.append(f"SSR {'on' if self.ssr.enabled else 'off'}{averaged}, IBL {'on' if self.ibl else 'off'} "
                     f"({self.ibl_specular.label()}), bloom {'on' if self.bloom else 'off'}")
        return " | ".join(parts)
