"""``penumbra bench scale --quick`` at tiny sizes, and the generated scene it measures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import penumbra_scale


def test_knot_is_closed_and_outward():
    positions, faces = penumbra_scale.knot_mesh()
    assert len(faces) == 30000 and positions.dtype == np.float32 and faces.dtype == np.int32
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert (counts == 2).all()  # every edge shared by exactly two triangles: 2-manifold, closed
    tri = positions[faces].astype(np.float64)
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    assert volume > 0 and positions[:, 1].min() == 0.0  # outward winding, resting on the floor


def test_bench_scale_quick(tmp_path: Path, capsys):
    import penumbra_cli

    json_path = tmp_path / "scale.json"
    assert penumbra_cli.main(["bench", "scale", "--quick", "--triangles", "600", "--size", "64x36",
                              "--methods", "volume,map", "--json", str(json_path)]) == 0
    result = json.loads(json_path.read_text())
    runs = {(e["series"], e["n_view"], e["n_behind"], e["lights"]): e for e in result["results"]}
    assert set(runs) == {("in view", 1, 0, 1), ("in view", 4, 0, 1), ("behind", 1, 4, 1), ("lights", 1, 0, 1),
                         ("lights", 1, 0, 2)}
    triangles = result["mesh"]["triangles"]
    for (series, n_view, n_behind, lights), entry in runs.items():
        assert set(entry["frame_ms"]) == {"volume", "map"} and all(ms > 0 for ms in entry["frame_ms"].values())
        assert entry["render_triangles"] == (n_view + n_behind) * triangles + 2  # the copies and the floor
        assert len(entry["silhouette_edges"]) == lights and all(s > 0 for s in entry["silhouette_edges"])
    # the copies share one mesh and caster: the pack grows by each copy's records only
    assert runs[("in view", 4, 0, 1)]["pack_bytes"] > runs[("in view", 1, 0, 1)]["pack_bytes"]
    assert runs[("behind", 1, 4, 1)]["pack_bytes"] > runs[("in view", 4, 0, 1)]["pack_bytes"]
    ratios = result["bake_ratio"]
    assert set(ratios) == {"1", "4"} and ratios["1"] == 1.0
    assert ratios["4"] == runs[("in view", 4, 0, 1)]["bake_s"] / runs[("in view", 1, 0, 1)]["bake_s"]
    out = capsys.readouterr().out
    assert "scale bench" in out and f"N=4 {ratios['4']:.2f}×" in out


def _adjacency(faces: np.ndarray) -> np.ndarray:
    """(T, 6) GL_TRIANGLES_ADJACENCY of a closed mesh: (v0, opposite across v0v1, v1, ..., v2, across v2v0)."""
    third = {}
    for a, b, c in faces:
        for u, v, w in ((a, b, c), (b, c, a), (c, a, b)):
            third[(u, v)] = w
    return np.array([[a, third[(b, a)], b, third[(c, b)], c, third[(a, c)]] for a, b, c in faces], np.uint32)


def test_silhouette_edges_of_a_cube():
    """A unit cube seen from far along (1, 1, 1) has the 6-edge hexagon as silhouette, from far along +x the
    4 edges of the +x face (the edges between front and back faces, counted from first principles)."""
    from types import SimpleNamespace

    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float32)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    centre = corners.mean(axis=0)
    for k, t in enumerate(faces):  # orient outward
        p = corners[t]
        if np.dot(np.cross(p[1] - p[0], p[2] - p[0]), p[0] - centre) < 0:
            faces[k] = t[::-1]
    cube = SimpleNamespace(positions=corners, adjacency=_adjacency(faces))
    assert penumbra_scale.silhouette_edges([cube], (100.0, 100.0, 100.0)) == 6
    assert penumbra_scale.silhouette_edges([cube], (100.0, 0.5, 0.5)) == 4
    assert penumbra_scale.silhouette_edges([cube, cube], (100.0, 0.5, 0.5)) == 8
