"""Heat-map cells from summary entries, their SVG, and the benchmark's task timings."""

from __future__ import annotations

from typing import Any

from gbtest.bench.sweep import task_timings
from gbtest.report.heatmap import MAX_COLUMNS, cell_value, heatmap_data, heatmap_svg

LAYOUT = {"axes": {"scenario": ["s"], "fault": ["none", "open"], "oil": [20.0, 80.0]}}


def _entry(fault: str, oil: float, verdict: str, peak: float | None) -> dict[str, Any]:
    shifts = [] if peak is None else [
        {"frm": "1", "to": "2", "peak_jerk": 3.0, "oncoming_peak_bar": {"E": peak}},
        {"frm": "2", "to": "3", "peak_jerk": 9.0, "oncoming_peak_bar": {"D": 1.0}},
    ]  # fmt: skip
    return {"name": f"s[fault={fault},oil={oil}]", "id": f"id-{fault}-{oil}", "sweep": "m",
            "verdict": verdict, "variant": {"scenario": "s", "fault": fault, "oil": oil},
            "shifts": shifts, "emergency": None}  # fmt: skip


def test_cells_follow_the_axes_and_leave_what_did_not_run_empty() -> None:
    entries = [_entry("none", 20.0, "pass", 5.0), _entry("open", 80.0, "fail", None),
               _entry("none", 80.0, "pass", 6.5), {**_entry("open", 20.0, "pass", 1.0),
                                                   "sweep": "other"}]  # fmt: skip
    d = heatmap_data(entries, "m", LAYOUT, {"value": "1-2.oncoming_peak_bar.E", "rows": "fault"})
    assert d.rows == ["none", "open"] and d.col_axes == ["oil"]  # one-valued axes left out
    assert d.cells == [[5.0, 6.5], [..., None]]  # another sweep's entry is not this one's
    assert d.ids[0] == ["id-none-20.0", "id-none-80.0"] and d.names[1][0] == ""
    verdicts = heatmap_data(entries, "m", LAYOUT, {"value": "verdict", "rows": "oil"})
    assert verdicts.rows == [20.0, 80.0] and verdicts.cells == [["pass", ...], ["pass", "fail"]]
    svg = heatmap_svg(d)
    assert svg.count('class="cell"') == 4 and ">6.5</text>" in svg and ">–</text>" in svg
    assert 'href="#s[fault=none,oil=20.0]"' in svg and "id-none-80.0" in svg


def test_a_kpi_is_the_first_matching_shifts() -> None:
    e = _entry("none", 20.0, "pass", 5.0)
    assert cell_value(e, "1-2.peak_jerk") == 3.0
    assert cell_value(e, "2-3.oncoming_peak_bar.D") == 1.0
    assert cell_value(e, "2-3.oncoming_peak_bar.E") is None  # no such element
    assert cell_value(e, "3-4.peak_jerk") is None  # no such shift
    assert cell_value(e, "verdict") == "pass"


def test_task_timings_count_the_gaps_between_a_workers_variants() -> None:
    runs = [("a", 0.0, 1.0), ("a", 1.5, 1.0), ("b", 0.2, 2.0), ("a", 2.6, 0.4)]
    entries = [{"run": {"worker": w, "started": t, "compute_s": c}} for w, t, c in runs]
    t = task_timings(entries)
    assert t["n"] == 4 and t["workers"] == 2
    assert abs(t["compute_s"] - 4.4) < 1e-12 and abs(t["span_s"] - 3.0) < 1e-12
    assert abs(t["gaps_s"] - 0.6) < 1e-12  # 1.0 -> 1.5 and 2.5 -> 2.6 on a; none on b


def test_the_value_scale_fits_beside_a_single_row() -> None:
    import re

    entries = [_entry("none", 20.0, "pass", 5.0), _entry("none", 80.0, "pass", 6.5)]
    layout = {"axes": {"scenario": ["s"], "fault": ["none"], "oil": [20.0, 80.0]}}
    d = heatmap_data(entries, "m", layout, {"value": "1-2.oncoming_peak_bar.E", "rows": "fault"})
    svg = heatmap_svg(d)
    found = re.search(r'<svg[^>]* height="([\d.]+)"', svg)
    assert found is not None
    swatch = r'<rect x="[\d.]+" y="([\d.]+)" width="16" height="16"'
    bottoms = [float(y) + 16.0 for y in re.findall(swatch, svg)]
    assert len(bottoms) == 6 and max(bottoms) <= float(found.group(1))


def test_a_heat_map_says_its_unit_and_draws_the_limit_as_a_contour() -> None:
    from gbtest.report.heatmap import value_unit

    assert value_unit("1-2.oncoming_peak_bar.E") == "bar" and value_unit("1-2.peak_jerk") == "m/s³"
    assert value_unit("emergency") == "s" and value_unit("verdict") == ""
    limit = {"name": "limit p/E", "signal": "p/E", "hi": 8e5, "lo": None, "passed": True,
             "expected": "max 8 bar in [4.2, 4.75] s"}  # fmt: skip
    entries = [{**_entry(f, oil, "pass", peak), "checks": [limit]}
               for f, oil, peak in (("none", 20.0, 5.0), ("none", 80.0, 9.0),
                                    ("open", 20.0, 8.5), ("open", 80.0, 7.0))]  # fmt: skip
    d = heatmap_data(entries, "m", LAYOUT, {"value": "1-2.oncoming_peak_bar.E", "rows": "fault"})
    assert d.beyond == [[False, True], [True, False]]
    assert d.limits == ["limit p/E: max 8 bar in [4.2, 4.75] s"]
    svg = heatmap_svg(d)
    assert "oncoming_peak_bar.E, bar by fault" in svg and "11.9" not in svg and " bar</text>" in svg
    (path,) = [ln for ln in svg.splitlines() if 'class="contour"' in ln]
    assert path.count("M") == 8  # two cells beyond the limit, apart: four edges each
    assert "the cells beyond it outlined" in svg
    # without a limit to be beyond, no contour
    value = {"value": "1-2.oncoming_peak_bar.E", "rows": "fault"}
    bare = heatmap_svg(heatmap_data([_entry("none", 20.0, "pass", 5.0)], "m", LAYOUT, value))
    assert 'class="contour"' not in bare


def test_past_max_columns_the_last_axes_fold_into_cells_of_counts_and_maxima() -> None:
    """A grid too wide to read keeps the first column axes that fit MAX_COLUMNS; each cell
    then holds all the variants of the folded axes' values: its passes of them, or for a
    value the largest, named."""
    layout = {"axes": {"scenario": ["s"], "oil": [20.0, 80.0], "a": list(range(MAX_COLUMNS)),
                       "b": [0, 1, 2]}}  # fmt: skip
    entries = []
    for oil in (20.0, 80.0):
        for a in range(MAX_COLUMNS):
            for b in (0, 1, 2):
                peak = oil / 10 + b  # b = 2 the largest
                verdict = "fail" if oil == 80.0 and b > 0 else "pass"
                entries.append({"name": f"s[{oil},{a},{b}]", "id": f"{oil}-{a}-{b}",
                                "sweep": "m", "verdict": verdict,
                                "variant": {"scenario": "s", "oil": oil, "a": a, "b": b},
                                "shifts": [{"frm": "1", "to": "2",
                                            "oncoming_peak_bar": {"E": peak}}]})  # fmt: skip
    peak = heatmap_data(entries, "m", layout, {"value": "1-2.oncoming_peak_bar.E", "rows": "oil"})
    assert peak.col_axes == ["a"] and peak.folded == ["b"] and len(peak.cols) == MAX_COLUMNS
    assert peak.cells[0] == [4.0] * MAX_COLUMNS and peak.cells[1] == [10.0] * MAX_COLUMNS
    assert peak.names[1][3] == "s[80.0,3,2]" and peak.counts[1][3] == 3
    verdicts = heatmap_data(entries, "m", layout, {"value": "verdict", "rows": "oil"})
    assert verdicts.passed[0] == [3] * MAX_COLUMNS and verdicts.passed[1] == [1] * MAX_COLUMNS
    assert verdicts.cells[1][0] == "fail" and verdicts.names[1][0] == "s[80.0,0,1]"  # the worst
    svg = heatmap_svg(verdicts)
    assert ">3/3</text>" in svg and ">1/3</text>" in svg and "over b" in svg
    assert "1 of 3 variants passed; the worst: s[80.0,0,1]" in svg
    narrow = {"axes": {**layout["axes"], "a": [0, 1]}}  # 2 x 3 columns fit: nothing folded
    kept = [e for e in entries if e["variant"]["a"] < 2]
    assert heatmap_data(kept, "m", narrow, {"value": "verdict", "rows": "oil"}).folded == []
