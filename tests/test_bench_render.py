"""`penumbra bench render` times what it says: SSR's steps apart with SSR on only (and what they add
against the SSR-off frame: issue 18's ratio), and the LOD casters' shadow error against the full
casters beside their volume-pass time."""

from __future__ import annotations

from runtime.bench import bench_render, format_table


def test_bench_render_reports_ssr_steps_and_the_lod_error(demo_pack):
    result = bench_render(demo_pack, size=(64, 36), frames=1, warmup=0)
    by_name = {entry["configuration"]: entry for entry in result["results"]}
    off, hiz, linear = (by_name["scene methods, SSR off"], by_name["scene methods, SSR on (hiz trace)"],
                        by_name["scene methods, SSR on (linear trace)"])
    for entry in (hiz, linear):
        assert {"ssr:hiz", "ssr:trace", "ssr:mips", "composite"} <= set(entry["passes_ms"])
    assert hiz["ssr"]["trace"] == "hiz" and linear["ssr"]["trace"] == "linear"
    assert not any(name.startswith("ssr:") for name in off["passes_ms"]) and "composite" in off["passes_ms"]
    for entry in (hiz, linear):  # issue 18's figure: what SSR adds against the SSR-off frame of the same run
        cost = entry["ssr_cost"]
        assert set(cost["steps_ms"]) == {n for n in entry["passes_ms"] if n.startswith("ssr:")} \
            | {"lighting (beyond SSR off)", "composite (beyond SSR off)"}
        assert cost["ssr_ms"] == sum(cost["steps_ms"].values()) and cost["frame_off_ms"] == off["frame_wall_ms"]
        assert cost["ratio"] == cost["ssr_ms"] / cost["frame_off_ms"] and cost["target"] == 0.25
        for key in ("ssr_cost_first_frame", "ssr_cost_moving"):  # the same target on a first and a moving frame
            assert entry[key]["target"] == 0.25 and entry[key]["ratio"] > 0.0
        adding, converged = entry["ssr_cost_window_still_accumulating"], entry["ssr_cost_window_still_converged"]
        assert {"ssr:trace", "ssr:accumulate"} <= set(adding["steps_ms"])  # a first frame's steps and the mean
        assert set(converged["steps_ms"]) == {"ssr:converged", "lighting (beyond SSR off)"}  # no SSR step at all
        assert "target" not in adding and adding["still_frames"] == 16
    assert "ssr_cost" not in off
    lod, full = (entry for name, entry in by_name.items() if name.endswith("casters)"))
    assert lod["casters"] == "lod" and full["casters"] == "full"
    assert lod["caster_triangles"] < full["caster_triangles"]
    assert full["shadow_mismatch_vs_full"] == 0.0
    assert 0.0 <= lod["shadow_mismatch_vs_full"] < 0.05  # the reduced casters throw nearly the same shadow
    table = format_table(result)
    assert "shadow pixels unlike full casters" in table and "ssr:trace" in table and "the SSR-off frame" in table
    for label in ("camera still", "first frame (no history)", "camera orbiting"):  # each with its verdict
        line = next(line for line in table.splitlines() if f"SSR cost, {label}" in line)
        assert line.endswith(": met") or line.endswith(": not met")
    assert "SSR cost, window's still image, converged" in table


def test_config_groups_interleave_only_runs_of_one_key():
    from runtime.bench import config_groups

    configs = [{"name": "a"}, {"name": "b", "interleave": "ssr"}, {"name": "c", "interleave": "ssr"},
               {"name": "d"}, {"name": "e", "interleave": "ssr"}, {"name": "f", "interleave": "x"}]
    assert [[c["name"] for c in g] for g in config_groups(configs)] == [["a"], ["b", "c"], ["d"], ["e"], ["f"]]
