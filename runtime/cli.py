"""The runtime's commands (``python -m runtime``): inspect, render, demo, bench render.

``penumbra`` (``penumbra_cli``) adds the bake commands on top of these. Every
command reports user errors as one line on stderr and exits non-zero;
``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import functools
import json
import re
import sys
from pathlib import Path

from penumbra_core.records import SHADOW_METHODS
from penumbra_core.render_settings import IBL_MAX_SAMPLES, IBL_SPECULAR_METHODS, WINDOW_STILL_FRAMES
from runtime.errors import PenumbraError


def _inspect(args: argparse.Namespace) -> int:
    from runtime import pack_summary
    from runtime.pack import open_pack

    with open_pack(args.pack) as pack:
        summary = pack_summary.summarize(pack)
        if args.export is not None:
            written = pack_summary.export(pack, Path(args.export))
            summary["exported"] = [str(p) for p in written]
    if args.json:
        print(json.dumps(summary, indent=2, sort_keys=True))
    else:
        print(pack_summary.format_summary(summary))
        if args.export is not None:
            print(f"exported {len(summary['exported'])} files to {args.export}")
    return 0


_DIGITS = re.compile(r"[0-9]{1,6}")


def parse_size(text: str) -> tuple[int, int]:
    """``WxH`` in pixels, each side 1 to :data:`~penumbra_core.schema.MAX_RENDER_SIZE`."""
    from penumbra_core.schema import MAX_RENDER_SIZE

    width, sep, height = text.lower().partition("x")
    if not sep or not _DIGITS.fullmatch(width) or not _DIGITS.fullmatch(height):
        raise argparse.ArgumentTypeError(f"expected WxH in pixels (e.g. 640x360), got {text!r}")
    size = int(width), int(height)
    if not all(1 <= side <= MAX_RENDER_SIZE for side in size):
        raise argparse.ArgumentTypeError(f"each side must be 1 to {MAX_RENDER_SIZE} pixels, got {text!r}")
    return size


def parse_vec3(text: str) -> tuple[float, float, float]:
    """``X,Y,Z``: three finite numbers, held to the scene records' position rule (penumbra_core.schema)."""
    from penumbra_core.schema import POSITION

    try:
        values = [float(p) for p in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or POSITION.problem(values):
        raise argparse.ArgumentTypeError(f"expected X,Y,Z (three finite numbers, each within "
                                         f"±{POSITION.high:g}), got {text!r}")
    return POSITION.convert(values)


def _number(rule_of_view: str, what: str):
    """An argparse type: a number held to the View record's rule ``rule_of_view`` (``fov``)."""

    def parse(text: str) -> float:
        from penumbra_core.schema import VIEW, Number

        rule = VIEW.fields[rule_of_view] if rule_of_view else Number(0.0, exclusive_minimum=True)
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        reason = rule.problem(value)
        if reason:
            raise argparse.ArgumentTypeError(f"{what} {reason}")
        return value

    return parse


parse_fov = _number("fov", "a field of view in degrees")
parse_exposure = _number("", "a positive exposure")


def parse_count(text: str) -> int:
    if not _DIGITS.fullmatch(text) or int(text) < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number ≥ 1, got {text!r}")
    return int(text)


def parse_shadow(text: str) -> tuple[str, str]:
    """``LIGHT=METHOD``, the method one of :data:`penumbra_core.records.SHADOW_METHODS`."""
    from penumbra_core import records

    light, sep, method = text.partition("=")
    if not sep or not light or not method:
        raise argparse.ArgumentTypeError(f"expected LIGHT=METHOD, got {text!r}")
    if method not in records.SHADOW_METHODS:
        raise argparse.ArgumentTypeError(f"--shadow {text}: unknown method {method!r} "
                                         f"(methods: {', '.join(records.SHADOW_METHODS)})")
    return light, method


_AOV = re.compile(r"[a-z0-9_]+(:[A-Za-z0-9_.-]+)?")


def parse_aov(text: str) -> str:
    """An AOV name (``beauty``, ``mask:key``); whether the frame offers it is checked when it is built."""
    if not _AOV.fullmatch(text):
        raise argparse.ArgumentTypeError(f"expected an AOV name like beauty or mask:LIGHT, got {text!r}")
    return text


def parse_view(text: str) -> str:
    from penumbra_core.schema import NAME

    reason = NAME.problem(text)
    if reason:
        raise argparse.ArgumentTypeError(f"expected a view name, got {text!r}")
    return text


def parse_ibl_samples(text: str) -> int:
    """A whole number held to the ``[render] ibl_samples`` rule (penumbra_core.render_settings)."""
    from penumbra_core.render_settings import ibl_problem

    count = parse_count(text)
    problem = ibl_problem("samples", count)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return count


def parse_on_off(text: str) -> bool:
    if text not in ("on", "off"):
        raise argparse.ArgumentTypeError(f"expected on or off, got {text!r}")
    return text == "on"


def _named(text: str, what: str) -> tuple[str, str]:
    name, sep, value = text.partition("=")
    if not sep or not name or not value:
        raise argparse.ArgumentTypeError(f"expected NAME={what}, got {text!r}")
    return name, value


def parse_light_position(text: str) -> tuple[str, tuple[float, float, float]]:
    """``NAME=X,Y,Z``: move light NAME there (whether it exists is checked against the scene)."""
    name, value = _named(text, "X,Y,Z")
    try:
        return name, parse_vec3(value)
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"{name}=: {exc}") from None


def _light_number(field_name: str, what: str):
    """An argparse type: ``NAME=VALUE``, VALUE held to the Light record's rule ``field_name``."""

    def parse(text: str) -> tuple[str, float]:
        from penumbra_core.schema import LIGHT

        name, value = _named(text, "VALUE")
        try:
            number = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected NAME={what}, got {text!r}") from None
        reason = LIGHT.fields[field_name].problem(number)
        if reason:
            raise argparse.ArgumentTypeError(f"{text}: {what} {reason}")
        return name, number

    return parse


parse_light_intensity = _light_number("intensity", "an intensity")
parse_light_radius = _light_number("radius", "a radius in metres")


def add_scene_options(parser: argparse.ArgumentParser) -> None:
    """The settings ``render`` and ``demo`` share with the demo window's overlay."""
    parser.add_argument("--light", action="append", type=parse_light_position, metavar="NAME=X,Y,Z",
                        help="move a light (repeatable; negative coordinates work)")
    parser.add_argument("--light-intensity", action="append", type=parse_light_intensity, metavar="NAME=VALUE",
                        help="a light's intensity (radiance at 1 m = colour x intensity)")
    parser.add_argument("--light-radius", action="append", type=parse_light_radius, metavar="NAME=METRES",
                        help="a light's radius (sphere lights: the penumbra's size)")
    parser.add_argument("--ibl", type=parse_on_off, default=True, metavar="on|off",
                        help="image based lighting from the environment (default on)")
    parser.add_argument("--bloom", type=parse_on_off, default=True, metavar="on|off", help="bloom (default on)")
    parser.add_argument("--exposure", type=parse_exposure, default=1.0)
    parser.add_argument("--ssr", type=parse_on_off, metavar="on|off",
                        help="screen-space reflections (default: the scene's [render] ssr; R toggles them in "
                        "the window)")
    parser.add_argument("--ibl-specular", choices=IBL_SPECULAR_METHODS,
                        help="environment specular: the split sum or filtered importance sampling "
                        "(default: the scene's [render] ibl_specular; G toggles it in the window)")
    parser.add_argument("--ibl-samples", type=parse_ibl_samples, metavar="N",
                        help=f"samples per pixel of --ibl-specular importance, 1 to {IBL_MAX_SAMPLES} "
                        "(default: the scene's [render] ibl_samples)")


def scene_edit(args: argparse.Namespace):
    """scene -> scene with the light options applied (None when there are none)."""
    positions, intensities, radii = (dict(getattr(args, name) or []) for name in
                                     ("light", "light_intensity", "light_radius"))
    if not (positions or intensities or radii):
        return None
    from runtime.demo_controls import edit_lights

    return functools.partial(edit_lights, positions=positions, intensities=intensities, radii=radii)


def _render(args: argparse.Namespace) -> int:
    from runtime.render import CameraRequest, render_to_folder

    request = CameraRequest(view=args.view, eye=args.eye, target=args.target, fov=args.fov)
    files, notes = render_to_folder(args.pack, args.out, size=args.size, aovs=args.aov or ["beauty", "ldr"],
                                    shadows=dict(args.shadow or []), request=request, casters=args.casters,
                                    exposure=args.exposure, ssr=args.ssr, ibl=args.ibl, bloom=args.bloom,
                                    edit_scene=scene_edit(args), ibl_specular=args.ibl_specular,
                                    ibl_samples=args.ibl_samples, ssr_frames=args.ssr_frames)
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    for path in files:
        print(path)
    return 0


def _add_render(commands: argparse._SubParsersAction) -> None:
    render = commands.add_parser("render", help="render one frame of a pack and write AOVs")
    render.add_argument("pack", type=Path)
    render.add_argument("--view", type=parse_view, help="a named view of the scene (default: its first view)")
    render.add_argument("--eye", type=parse_vec3, metavar="X,Y,Z")
    render.add_argument("--target", type=parse_vec3, metavar="X,Y,Z")
    render.add_argument("--fov", type=parse_fov, metavar="DEG", help="vertical field of view")
    render.add_argument("--size", type=parse_size, default=(640, 360), metavar="WxH")
    render.add_argument("--aov", nargs="+", action="extend", type=parse_aov, metavar="NAME",
                        help="beauty ldr position normal depth albedo material mask:LIGHT visibility:LIGHT "
                        "ssr_source ssr ssr_hit reflection ... (docs/aovs.md)")
    render.add_argument("--shadow", nargs="+", action="extend", type=parse_shadow, metavar="LIGHT=METHOD",
                        help=f"override a light's shadow method ({', '.join(SHADOW_METHODS)})")
    render.add_argument("--casters", choices=("lod", "full"), default="lod",
                        help="draw the reduced-LOD casters (default) or the full-resolution ones")
    add_scene_options(render)
    render.add_argument("--ssr-frames", type=parse_count, default=1, metavar="N",
                        help="a still image: the glossy reflections averaged over N frames of moved lobe samples "
                        "(default 1; 16 to 64 converge, docs/ssr.md)")
    render.add_argument("--out", type=Path, required=True, help="folder for the AOV files")
    render.set_defaults(handler=_render)


def _demo(args: argparse.Namespace) -> int:
    from runtime import window
    from runtime.demo import run_headless

    shadows = dict(args.shadow or [])
    edit = scene_edit(args)
    if args.headless or not window.display_available():
        run_headless(args.pack, args.out, size=args.size or (960, 540), frames=args.frames, shadows=shadows,
                     debug4=args.debug4, ssr=args.ssr, ibl=args.ibl, bloom=args.bloom, exposure=args.exposure,
                     edit_scene=edit, ibl_specular=args.ibl_specular, ibl_samples=args.ibl_samples)
        return 0
    import dataclasses

    from runtime.pack import open_pack
    from runtime.scene import load_scene

    with open_pack(args.pack) as pack:
        scene = load_scene(pack)
        if edit is not None:
            scene = edit(scene)
        ssr = None if args.ssr is None else dataclasses.replace(scene.render.ssr, enabled=args.ssr)
        return window.run_window(scene, size=args.size or (1280, 720), shadows=shadows,
                                 max_frames=args.max_frames, screenshot=args.screenshot, debug4=args.debug4, ssr=ssr,
                                 ibl=args.ibl, bloom=args.bloom, exposure=args.exposure,
                                 overlay=not args.no_overlay, ssr_frames=args.ssr_frames,
                                 ibl_specular=scene.render.ibl.overridden(args.ibl_specular, args.ibl_samples))


def _add_demo(commands: argparse._SubParsersAction) -> None:
    demo = commands.add_parser("demo", help="the demo: a window when a display exists, else PNG frames "
                               "of its views and a camera orbit")
    demo.add_argument("pack", nargs="?", type=Path, default=Path("assets_built/demo.pack"))
    add_show_options(demo, default_out=Path("out/demo"))
    demo.set_defaults(handler=_demo)


def add_show_options(parser: argparse.ArgumentParser, *, default_out: Path) -> None:
    """The options of showing a pack, in a window or headless (``demo``, and ``penumbra view``)."""
    parser.add_argument("--headless", action="store_true", help="write frames even when a display exists")
    parser.add_argument("--out", type=Path, default=default_out, help="headless: folder for the frames "
                        f"(default {default_out})")
    parser.add_argument("--size", type=parse_size, metavar="WxH", help="default 1280x720 window, 960x540 headless")
    parser.add_argument("--frames", type=parse_count, default=24, help="headless: frames in the orbit")
    add_scene_options(parser)
    parser.add_argument("--no-overlay", action="store_true", help="window: start with the ImGui overlay hidden "
                        "(H shows it)")
    parser.add_argument("--max-frames", type=parse_count, help="window: close after this many frames")
    parser.add_argument("--ssr-frames", type=parse_count, default=WINDOW_STILL_FRAMES, metavar="N",
                        help="window: while the camera stands still, average up to N frames of moved glossy "
                             f"reflection samples (default {WINDOW_STILL_FRAMES}; 1: every frame one frame)")
    parser.add_argument("--screenshot", type=Path, help="window: with --max-frames, save the last frame as PNG")
    parser.add_argument("--shadow", nargs="+", action="extend", type=parse_shadow, metavar="LIGHT=METHOD")
    parser.add_argument("--debug4", action="store_true", help="headless: also write debug4_<view>.png, the "
                        "four-textures view of each view; window: start with it on (F4 toggles it)")


def show_pack(pack: Path, args: argparse.Namespace) -> int:
    """Show ``pack`` with the options of :func:`add_show_options`: the window, or headless frames."""
    return _demo(argparse.Namespace(**{**vars(args), "pack": pack}))


def bench_render(args: argparse.Namespace) -> int:
    from runtime import bench

    return bench.run(args.pack, size=args.size, view=args.view, frames=args.frames, json_path=args.json)


def add_bench_render_options(parser: argparse.ArgumentParser) -> None:
    """Options of ``bench render`` (shared with ``penumbra bench``)."""
    parser.add_argument("--pack", type=Path, default=Path("assets_built/demo.pack"))
    parser.add_argument("--size", type=parse_size, default=(640, 360), metavar="WxH")
    parser.add_argument("--view", type=parse_view, help="named view (default: the first)")
    parser.add_argument("--frames", type=parse_count, default=5, help="measured frames per configuration")
    parser.add_argument("--json", type=Path, help="also write the figures as JSON to this file")


def _add_bench(commands: argparse._SubParsersAction) -> None:
    bench = commands.add_parser("bench", help="benchmarks: per-pass render times")
    bench.add_argument("target", choices=["render"])
    add_bench_render_options(bench)
    bench.set_defaults(handler=bench_render)


def add_runtime_commands(commands: argparse._SubParsersAction, *, with_bench: bool = True) -> None:
    """Register the commands that need only the runtime."""
    inspect = commands.add_parser("inspect", help="summarize a pack; export its casters")
    inspect.add_argument("pack", type=Path)
    inspect.add_argument("--json", action="store_true", help="print the summary as JSON")
    inspect.add_argument("--export", metavar="DIR", help="write casters (PLY, world space), their adjacency "
                         "(.npy uint32 T×6) and the shadow centers")
    inspect.set_defaults(handler=_inspect)
    _add_render(commands)
    _add_demo(commands)
    if with_bench:
        _add_bench(commands)


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line, like every other user error (exit status 2):
    ``PROG: error: --size: expected WxH ...`` with the top-level PROG; ``--help`` still shows the usage."""

    def __init__(self, *args, root: str | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.root = root or self.prog

    def error(self, message: str):
        message = " ".join(message.split())
        if message.startswith("argument "):
            option, _, reason = message[len("argument "):].partition(": ")
            message = reason if reason.startswith(option.split("/")[-1] + " ") else f"{option}: {reason}"
        self.exit(2, f"{self.root}: error: {message}\n")


def make_parser(prog: str, register) -> argparse.ArgumentParser:
    parser = OneLineParser(prog=prog, description="Penumbra: shadow volumes, soft shadows and "
                           "PBR with IBL — bake and runtime.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                     parser_class=functools.partial(OneLineParser, root=prog))
    register(commands)
    return parser


#: Options whose value may start with '-' (a negative number): joined to it as ``--opt=-4,2,3``.
VECTOR_OPTIONS = ("--eye", "--target", "--light", "--exposure", "--light-intensity", "--light-radius")


def join_negative_vectors(argv: list[str]) -> list[str]:
    """``--eye -4,2,3`` → ``--eye=-4,2,3``: argparse takes a value starting with '-' for an option."""
    joined, i = [], 0
    while i < len(argv):
        value = argv[i + 1] if i + 1 < len(argv) else ""
        if argv[i] in VECTOR_OPTIONS and value[:1] == "-" and (value[1:2].isdigit() or value[1:2] == "."):
            joined.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            joined.append(argv[i])
            i += 1
    return joined


def run(parser: argparse.ArgumentParser, argv: list[str] | None) -> int:
    """Parse ``argv``, dispatch, and turn user errors into one line and exit status 2."""
    args = parser.parse_args(join_negative_vectors(sys.argv[1:] if argv is None else list(argv)))
    try:
        return args.handler(args)
    except PenumbraError as exc:
        if args.debug:
            raise
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted", file=sys.stderr)
        return 130


def main(argv: list[str] | None = None) -> int:
    return run(make_parser("python -m runtime", add_runtime_commands), argv)
