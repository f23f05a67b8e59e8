"""A run's results are streamed: the summary writer and report.html hold no entry per
variant, so 2,000 results cost the client what 200 do. Cheap fake results (one parsed
scenario, no simulation); sizes and traced memory, never timings."""

from __future__ import annotations

import copy
import gc
import json
import tracemalloc
import xml.etree.ElementTree as ET
from pathlib import Path

from support import ROOT

from gbtest.report.entries import JOURNAL, iter_summary
from gbtest.report.html import MAX_LISTED, MAX_SWEEP_PLOTS, build_html
from gbtest.report.summary import SummaryWriter, read_earlier
from gbtest.run.runner import ScenarioResult
from gbtest.scenario.load import load_scenarios
from gbtest.scoring.results import CheckResult

SCENARIO = ROOT / "sweeps" / "calibration" / "fill_a_open_loop.toml"
PLOT = "<svg>" + "x" * 20_000 + "</svg>"  # a failure's plots, as a worker draws them
TEMPS = [-20.0 + 15.0 * k for k in range(10)]
LAYOUT = {
    "file": "grid.toml",
    "description": "a fake grid",
    "axes": {
        "scenario": ["fill_a_open_loop"],
        "initial.oil_temp_c": TEMPS,
        "a": list(range(10)),
        "b": list(range(10)),
        "c": list(range(100)),
    },
    "heatmaps": [{"value": "verdict", "rows": "initial.oil_temp_c"}],
}


BASE = load_scenarios(SCENARIO)[0]


def _result(k: int, every: int = 7) -> tuple[ScenarioResult, int, dict[str, object]]:
    """The k-th variant of the fake grid: fails where k % every == 0, with plots then."""
    sc = copy.copy(BASE)
    values = {"scenario": "fill_a_open_loop", "initial.oil_temp_c": TEMPS[k % 10],
              "a": k // 10 % 10, "b": k // 100 % 10, "c": k // 1000}  # fmt: skip
    sc.name, sc.variant = f"fill_a_open_loop[{k}]", values
    failed = k % every == 0
    check = CheckResult("limit p/A", "max 3 bar", "max 3.2 bar" if failed else "max 1.1 bar",
                        ["p/A exceeds max 3 bar"] if failed else [], signal="p/A",
                        hi=3e5, unit="bar", scale=1e5)  # fmt: skip
    r = ScenarioResult(sc, "causal", "fail" if failed else "pass",
                       list(check.failures), ["1"], {}, checks=[check], wall_s=0.01,
                       plot_svg=PLOT if failed else None)  # fmt: skip
    r.trace_file = Path("/nonexistent/trace.npz")  # written where it ran, in the real run
    r.stats["trace_sha256"] = f"{k:016x}"
    return r, k, {"sweep": "grid", "id": f"{k:016x}"}  # the client's id of it


def _feed(w: SummaryWriter, ks: range, every: int = 7) -> None:
    # in no position order: a run's results come in as they finish
    for k in sorted(ks, key=lambda k: (k * 7919) % len(ks)):
        r, pos, extra = _result(k, every)
        r.trace_file = w.out / "traces" / "t.npz"
        w.add(r, pos, extra)


def _held(w: SummaryWriter) -> tuple[int, int, list[int]]:
    return len(w.plots), sum(map(len, w.plots.values())), sorted(map(len, w._plotted.values()))


def test_the_writer_holds_the_same_after_2000_results_as_after_200(tmp_path: Path) -> None:
    w = SummaryWriter(tmp_path, sweeps={"grid": LAYOUT})
    _feed(w, range(200))
    gc.collect()
    tracemalloc.start(1)  # an allocation is blamed on the line of gbtest/report that made it
    held_200 = _held(w)
    before = tracemalloc.take_snapshot()
    _feed(w, range(200, 2200))
    gc.collect()
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    # what the writer allocated while the 2,000 came and still holds
    writer = [tracemalloc.Filter(True, str(ROOT / "gbtest" / "report" / "*"))]
    grown = sum(d.size_diff for d in after.filter_traces(writer).compare_to(
        before.filter_traces(writer), "filename"))  # fmt: skip
    held_2200 = _held(w)
    w.close()
    assert held_200 == held_2200 == (MAX_SWEEP_PLOTS, MAX_SWEEP_PLOTS * len(PLOT),
                                     [MAX_SWEEP_PLOTS])  # fmt: skip
    # the plots kept are those report.html draws: the lowest positions that failed
    assert set(w.plots) == {f"fill_a_open_loop[{k}]" for k in range(0, 7 * 24, 7)}
    entry_bytes = (tmp_path / JOURNAL).stat().st_size / 2200
    # the index (position, offset, length: 24 bytes an entry) is all that grows; holding
    # the entries would cost more than their JSON's ~1 kB each
    assert grown / 2000 < min(64, entry_bytes / 10), (grown, entry_bytes)
    assert w.counts == {"pass": 2200 - 315, "fail": 315}


def test_summary_and_junit_are_rebuilt_from_the_journal_in_position_order(
    tmp_path: Path,
) -> None:
    kept = [(3, {"name": "kept", "id": "abc", "verdict": "pass", "file": "k.toml"})]
    w = SummaryWriter(tmp_path, kept, {"grid": LAYOUT})
    _feed(w, range(3))
    _feed(w, range(4, 30))
    w.add_error("bad.toml", "bad", "bad input\nsecond line")  # no position: after the last
    w.close()
    doc = json.loads((tmp_path / "summary.json").read_text())  # plain JSON, one entry a line
    names = [e["name"] for e in doc["scenarios"]]
    assert names == [f"fill_a_open_loop[{k}]" for k in range(3)] + ["kept"] + [
        f"fill_a_open_loop[{k}]" for k in range(4, 30)] + ["bad"]  # fmt: skip
    header, entries = iter_summary(tmp_path / "summary.json")
    assert list(entries) == doc["scenarios"]
    assert header["counts"] == doc["counts"] == {"pass": 25, "fail": 5, "error": 1}
    assert "scenarios" not in header and header["sweeps"] == {"grid": LAYOUT}
    # a summary in any other layout is read whole, the same
    (tmp_path / "summary.json").write_text(json.dumps(doc, indent=2))
    assert list(iter_summary(tmp_path / "summary.json")[1]) == doc["scenarios"]
    junit = ET.parse(tmp_path / "junit.xml").getroot()
    assert junit.attrib == {"tests": "31", "failures": "5", "errors": "1", "skipped": "0"}
    assert [c.attrib["name"] for c in junit.iter("testcase")] == names
    # --resume reads the journal, the kept entry in it too (the bad file has no id: it is
    # no variant to keep)
    earlier, sweeps = read_earlier(tmp_path)
    assert sorted(e["name"] for e in earlier) == sorted(set(names) - {"bad"})
    assert "grid" in sweeps
    assert not list(tmp_path.glob(".*tmp")) and not list(tmp_path.glob("*.cases*"))


def _report_peak(folder: Path, n: int) -> tuple[int, str]:
    w = SummaryWriter(folder, sweeps={"grid": LAYOUT})
    _feed(w, range(n), every=2)  # half fail: more than the report lists, at either size
    w.close()
    plots = dict(w.plots)
    gc.collect()
    tracemalloc.start()
    build_html(folder, plots)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak, (folder / "report.html").read_text()


def test_a_large_run_s_report_lists_its_failures_and_folds_its_heat_map(tmp_path: Path) -> None:
    small, page_small = _report_peak(tmp_path / "a", 1000)
    large, page = _report_peak(tmp_path / "b", 5000)
    assert MAX_LISTED <= 1000 // 2  # half fail: the report lists MAX_LISTED at either size
    assert page.count('<section id="fill_a_open_loop[') == MAX_LISTED
    assert f"{5000 - MAX_LISTED} more scenarios are not listed here" in page
    assert 'id="fill_a_open_loop[1]"' not in page  # a pass of a large run
    # the heat map: rows by oil temperature, columns a x b (100 > 40: b folded), c folded
    assert page.count('<g class="cell">') == 10 * 10
    assert "each cell: passed of its variants, over b, c" in page
    assert page.count("<svg>") == MAX_SWEEP_PLOTS  # the plots kept, no more
    # 5 times the variants, the page's size and the memory to build it alike
    assert len(page) < 1.3 * len(page_small) + 200_000
    assert large < 1.3 * small, (small, large)
