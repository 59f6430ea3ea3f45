"""``penumbra verify``: rebake from scratch in a temporary folder and compare byte for byte."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from bake.manifest import load_manifest
from bake.pipeline import Progress, bake, tool_versions
from penumbra_core.errors import PenumbraError
from penumbra_core.pack import PackError, open_pack


@dataclass
class VerifyReport:
    pack: Path
    identical: bool
    size: int = 0
    sections: int = 0
    differing: list[str] = field(default_factory=list)  # sections present in both whose bytes differ
    missing: list[str] = field(default_factory=list)  # in the rebake, not in the pack
    extra: list[str] = field(default_factory=list)  # in the pack, not in the rebake
    tool_changes: dict[str, tuple[str, str]] = field(default_factory=dict)  # name → (in pack, installed)


def _tool_changes(recorded: dict[str, str]) -> dict[str, tuple[str, str]]:
    installed = tool_versions()
    return {name: (recorded.get(name, "unrecorded"), version) for name, version in installed.items()
            if recorded.get(name) != version}


def verify(source: str | Path = "assets_src", out: str | Path = "assets_built",
           progress: Progress | None = None) -> VerifyReport:
    """Compare ``out/<scene>.pack`` with a clean rebake of ``source`` (no cache)."""
    manifest = load_manifest(source)
    pack_path = Path(out) / f"{manifest.name}.pack"
    if not pack_path.is_file():
        raise PenumbraError(f"{pack_path}: no pack to verify; run `penumbra bake` first")
    existing = pack_path.read_bytes()
    with open_pack(pack_path) as pack:
        recorded_tools = pack.metadata.get("tools", {})
    with tempfile.TemporaryDirectory(prefix="penumbra-verify-") as scratch:
        rebuilt_path = bake(source, scratch, use_cache=False, progress=progress).pack
        rebuilt = rebuilt_path.read_bytes()
        report = VerifyReport(pack=pack_path, identical=existing == rebuilt, size=len(existing),
                              tool_changes=_tool_changes(recorded_tools))
        with open_pack(pack_path) as old, open_pack(rebuilt_path) as new:
            report.sections = len(old.sections)
            if not report.identical:
                _diff_sections(old, new, report)
    return report


def _diff_sections(old, new, report: VerifyReport) -> None:
    for name, info in new.sections.items():
        if name not in old.sections:
            report.missing.append(name)
        elif old.sections[name].checksum != info.checksum or old.sections[name].shape != info.shape:
            report.differing.append(name)
    report.extra = [name for name in old.sections if name not in new.sections]
    if not (report.differing or report.missing or report.extra):
        report.differing.append("(layout: same sections and contents, different placement)")


def format_report(report: VerifyReport) -> str:
    lines = []
    for name, (recorded, installed) in sorted(report.tool_changes.items()):
        lines.append(f"note: the pack was baked with {name} {recorded}; installed is {installed}")
    if report.identical:
        lines.append(f"{report.pack}: identical to a clean rebake ({report.sections} sections, "
                     f"{report.size} bytes)")
        return "\n".join(lines)
    lines.append(f"{report.pack}: DIFFERS from a clean rebake")
    lines += [f"  section differs: {name}" for name in report.differing]
    lines += [f"  section only in the rebake: {name}" for name in report.missing]
    lines += [f"  section only in the pack: {name}" for name in report.extra]
    return "\n".join(lines)


__all__ = ["verify", "format_report", "VerifyReport", "PackError"]
