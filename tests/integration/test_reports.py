"""Reports of a run: junit.xml as a JUnit consumer reads it, its counts those of summary.json."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from junitparser import Error, Failure, JUnitXml, Properties, Skipped
from support import ROOT, interruptible
from typer.testing import CliRunner

from gbtest.cli import app


def test_junit_xml_parses_and_matches_the_summary(tmp_path: Path) -> None:
    (tmp_path / "s").mkdir()
    for name in ("stall_test.toml", "paper_fig15_e_overfill.toml"):
        (tmp_path / "s" / name).write_text((ROOT / "scenarios" / name).read_text())
    failing = (ROOT / "scenarios" / "launch_1_2_by_hand.toml").read_text()
    late = failing.replace('name = "launch_1_2_by_hand"', 'name = "late"').replace(
        "after = 3.0\nbefore = 3.4", 'after = 4.0\nbefore = 4.5\nid = "REQ-FF-7"'
    )
    late += '\n[expect.ids]\ngear_sequence = "REQ-SEQ-1"\n'
    (tmp_path / "s" / "late.toml").write_text(late)
    (tmp_path / "s" / "bad.toml").write_text("[scenario]\nname = 1\n")
    out = tmp_path / "r"
    res = CliRunner().invoke(app, ["run", str(tmp_path / "s"), "--out", str(out)])
    assert res.exit_code == 2  # a bad file
    summary = json.loads((out / "summary.json").read_text())
    xml = JUnitXml.fromfile(str(out / "junit.xml"))
    cases = {case.name: case for suite in xml for case in suite}
    assert set(cases) == {s["name"] for s in summary["scenarios"]}
    kinds = {name: {type(r) for r in case.result} for name, case in cases.items()}
    assert kinds["stall_test"] == set()
    assert kinds["paper_fig15_e_overfill"] == {Skipped}
    assert kinds["late"] == {Failure} and kinds["bad"] == {Error}
    assert xml.tests == len(summary["scenarios"])
    assert xml.failures == summary["counts"].get("fail", 0) == 1
    assert xml.errors == summary["counts"].get("error", 0) == 1
    assert xml.skipped == summary["counts"].get("xfail", 0) == 1
    failure = next(iter(cases["late"].result))
    assert "FF -> forward expected in [4, 4.5] s" in failure.message
    # the requirements each case traces to, as its properties (the failed one fails)
    props = {p.name: p.value for p in cases["late"].child(Properties)}
    assert props == {"requirements": "REQ-SEQ-1, REQ-FF-7", "requirement REQ-SEQ-1": "pass",
                     "requirement REQ-FF-7": "fail"}  # fmt: skip
    assert cases["stall_test"].child(Properties) is None  # no ids, no properties
    # every check in summary.json, passed ones too, with expected and measured values
    (entry,) = [e for e in summary["scenarios"] if e["name"] == "late"]
    by_name = {c["name"]: c for c in entry["checks"]}
    ff = by_name["event FF -> forward"]
    assert not ff["passed"] and ff["requirement"] == "REQ-FF-7" and ff["window"] == [4.0, 4.5]
    assert ff["expected"] == "in [4, 4.5] s" and ff["measured"].endswith(" s")
    assert by_name["gear_sequence"]["passed"] and by_name["gear_sequence"]["measured"] == "1 2"
    assert [f for c in entry["checks"] for f in c["failures"]] == entry["failures"]
    # the run itself: when, where, the command, gbtest's version and commit, the libraries
    import platform
    import socket
    import subprocess

    from gbtest import __version__

    run = summary["run"]
    assert run["gbtest"] == __version__ and run["host"] == socket.gethostname()
    assert run["python"] == platform.python_version() and run["libraries"]["numpy"]
    assert run["command"].startswith("gbtest") and run["started"][:4].isdigit()
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short=12", "HEAD"],
                          capture_output=True, text=True)  # fmt: skip
    if head.returncode == 0:  # a checkout
        assert run["git_commit"].split("+")[0] == head.stdout.strip()
    page = (out / "report.html").read_text()
    assert f"gbtest {__version__}" in page and run["host"] in page


def test_kpis_are_shown_to_the_digits_that_mean_something() -> None:
    from gbtest.report.html import _rounded

    assert _rounded(2.9e-11) == "0" and _rounded(-3e-8) == "0"
    assert _rounded(0.28799999999999937) == "0.288" and _rounded(13.2763) == "13.3"


def _chromium() -> str | None:
    import shutil

    return shutil.which("chromium") or shutil.which("chromium-browser")


ARTEFACTS = ROOT / "reports" / "test-artefacts"


def _dom(browser: str, url: str, flags: list[str]) -> str:
    """The page's DOM once its scripts ran, failing on any error its script throws."""
    import subprocess

    res = subprocess.run([browser, *flags, "--enable-logging=stderr", "--v=0", "--dump-dom", url],
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    errors = [ln for ln in res.stderr.splitlines() if "CONSOLE" in ln and "Uncaught" in ln]
    assert not errors, errors
    return res.stdout


def test_report_html_renders_in_headless_chromium(tmp_path: Path) -> None:
    import re
    import subprocess

    import pytest

    browser = _chromium()
    if browser is None:
        pytest.skip("chromium not installed (Debian package chromium; .ci/run installs it)")
    out = tmp_path / "r"
    scen = [str(ROOT / "scenarios" / n) for n in ("paper_n12.toml", "paper_fig15_e_overfill.toml")]
    assert CliRunner().invoke(app, ["run", *scen, "--out", str(out)]).exit_code == 0
    page = out / "report.html"
    text = page.read_text()
    # self-contained: its own script inline, nothing it would fetch
    assert "<script>" in text and not re.search(r"<script[^>]*\bsrc=|<link\b|<iframe|<img", text)
    assert not re.search(r"\bfetch\(|XMLHttpRequest|import\(|https?://", text.replace(
        "http://www.w3.org/2000/svg", ""))  # fmt: skip
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--window-size=1200,2400"]
    dom = _dom(browser, page.as_uri(), flags)
    assert dom.count("<svg") == 2 and 'class="xfail"' in dom and "paper_fig15_e_overfill" in dom
    fig15 = dom[dom.index('<section id="paper_fig15_e_overfill"') :]
    # why it failed: the reasons, in words, before the plots
    why = fig15[fig15.index('<div class="why xfail">') : fig15.index("</div>")]
    assert "p/E = 9.391e+05 Pa at 3.119 s exceeds max 300000 Pa" in why
    assert "|jerk| = 39.7 m/s³ at 3.148 s exceeds max 30 m/s³" in why
    # every check, passed ones too, expected and measured
    assert "Checks: 3 of 8 passed" in fig15 and "max 300000 Pa in [3.1, 3.2] s" in fig15
    # the failing signals plotted with their limits, the violations marked
    svg = fig15[fig15.index("<svg") : fig15.index("</svg>")]
    assert 'data-label="|jerk|"' in svg and 'data-label="p/E"' in svg
    limits = re.findall(r'<text class="limit"[^>]*>([^<]*)</text>', svg)
    assert "max 300000 Pa" in limits and "max 30 m/s³" in limits
    assert svg.count('class="shade violation"') >= 2 and 'class="marker"' in svg
    assert 'class="shade shift"' in svg and ">R</text>" in svg and ">N</text>" in svg
    assert ">E stuck</text>" in svg and ">E free</text>" in svg  # lanes, named
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTEFACTS / "report.png"
    shot.unlink(missing_ok=True)
    subprocess.run([browser, *flags, f"--screenshot={shot}", page.as_uri()],
                   capture_output=True, timeout=120, check=True)  # fmt: skip
    png = shot.read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert (width, height) == (1200, 2400)
    assert len(png) > 50_000  # plots drawn: a blank page compresses to a few kB
    # zoom: the KPI row's link zooms the plots to its shift, on load as on a click
    link = re.search(r'href="#(zoom=paper_fig15_e_overfill:([0-9.]+)-([0-9.]+))"', text)
    assert link is not None
    t0, t1 = float(link[2]), float(link[3])
    assert t0 < 3.1 < t1 < 3.9  # the 1->2 shift, commanded at 3.10 s
    zoomed = _dom(browser, f"{page.as_uri()}#{link[1]}", flags)
    fig = zoomed[zoomed.index('data-name="paper_fig15_e_overfill"') :]
    fig = fig[: fig.index("</svg>")]
    assert re.search(rf'data-t0="{t0:g}" data-t1="{t1:g}"', fig)
    ticks = [float(v) for v in re.findall(r'<text class="xtick"[^>]*>([-0-9.]+)</text>', fig)]
    assert len(ticks) >= 3 and t0 <= min(ticks) and max(ticks) <= t1  # the axis: the shift
    assert 'class="zoomed" transform="matrix(' in fig
    other = zoomed[zoomed.index('data-name="paper_n12"') :]
    assert "data-t0" not in other[: other.index(">")]  # the other scenario's plots stay whole
    # a screenshot of the zoomed scenario alone (headless Chromium paints no scrolled page)
    alone = out / "alone.html"
    hide = "<style>body > :not(#paper_fig15_e_overfill):not(#tip) { display: none; }</style>"
    alone.write_text(text.replace("</head>", f"{hide}</head>"))
    shot = ARTEFACTS / "report-zoomed.png"
    shot.unlink(missing_ok=True)
    subprocess.run([browser, *flags, f"--screenshot={shot}", f"{alone.as_uri()}#{link[1]}"],
                   capture_output=True, timeout=120, check=True)  # fmt: skip
    assert shot.stat().st_size > 50_000
    # the results table sorts by a header's click and filters by the text box
    harness = out / "harness.html"
    harness.write_text(
        text.replace(
            "</body>",
            """<script>
const t = document.querySelector("table.results"), th = t.querySelectorAll("thead th");
th[0].click(); th[0].click();  // scenario, descending
const f = document.getElementById("filter");
document.body.dataset.sorted = Array.from(t.tBodies[0].rows, r => r.cells[0].textContent).join("|");
f.value = "xfail"; f.dispatchEvent(new Event("input"));
document.body.dataset.shown = Array.from(t.tBodies[0].rows).filter(r => !r.hidden)
  .map(r => r.cells[0].textContent).join("|");
</script></body>""",
        )
    )
    checked = _dom(browser, harness.as_uri(), flags)
    assert 'data-sorted="paper_n12|paper_fig15_e_overfill"' in checked
    assert 'data-shown="paper_fig15_e_overfill"' in checked


def test_gbtest_report_rebuilds_the_html(tmp_path: Path) -> None:
    out = tmp_path / "r"
    scen = str(ROOT / "scenarios" / "stall_test.toml")
    assert CliRunner().invoke(app, ["run", scen, "--out", str(out)]).exit_code == 0
    (out / "report.html").unlink()
    res = CliRunner().invoke(app, ["report", str(out)])
    assert res.exit_code == 0 and (out / "report.html").is_file()
    assert "stall_test" in (out / "report.html").read_text()
    res = CliRunner().invoke(app, ["report", str(tmp_path / "nothing")])
    assert res.exit_code == 2 and "no summary.json" in res.stderr


def test_can_log_reads_back_with_python_can_and_matches_the_trace(tmp_path: Path) -> None:
    """BLF and ASC, read by python-can's own readers: one bus on one channel (as CANoe shows
    it), at absolute times from the run's start, the same frames in both."""
    import time

    import can
    import numpy as np

    from gbtest.can.dbc import Codec
    from gbtest.trace import load_trace

    out = tmp_path / "r"
    scen = str(ROOT / "scenarios" / "paper_n12_closed_loop.toml")
    before = time.time()
    assert CliRunner().invoke(app, ["run", scen, "--out", str(out)]).exit_code == 0
    entry = json.loads((out / "summary.json").read_text())["scenarios"][0]
    assert set(entry["can_log"]) == {"blf", "asc"}  # the default: both
    codec = Codec(ROOT / "reference" / "gearbox.dbc")
    blf = can.BLFReader(str(out / entry["can_log"]["blf"]))
    frames = list(blf)
    asc = list(can.ASCReader(str(out / entry["can_log"]["asc"])))
    assert {m.channel for m in frames} == {m.channel for m in asc} == {0}  # CAN 1 in both
    assert before - 1.0 < blf.start_timestamp < frames[0].timestamp + 1e-3 < before + 60.0
    assert [(m.arbitration_id, bytes(m.data), m.is_rx) for m in asc] == [
        (m.arbitration_id, bytes(m.data), m.is_rx) for m in frames
    ]
    assert [round(m.timestamp - asc[0].timestamp, 4) for m in asc] == [
        round(m.timestamp - frames[0].timestamp, 4) for m in frames
    ]
    for m in frames:  # back to the run's own time, from its start in summary.json (to the
        m.timestamp = round(m.timestamp - entry["t0_unix_s"], 5)  # log's 10 µs resolution)
    names = [codec.by_id[m.arbitration_id].name for m in frames]
    cycles = 6.0 / 0.01
    assert names.count("ENG_1") == cycles and names.count("EGS_ACT_1") == cycles
    assert names.count("HEALTH_ECM") == cycles / 10
    assert all(m.is_rx == (n.startswith("EGS_")) for m, n in zip(frames, names, strict=True))
    trace = load_trace(out / entry["trace"])
    eng = [(m.timestamp, codec.decode(m.arbitration_id, bytes(m.data))) for m in frames
           if codec.by_id[m.arbitration_id].name == "ENG_1"]  # fmt: skip
    assert all(d is not None and d.crc_ok for _, d in eng)
    t_frame = np.array([t for t, _ in eng[1:]])
    rpm = np.array([d.signals["EngineSpeed"] for _, d in eng[1:] if d is not None])
    idx = np.searchsorted(trace["t"], t_frame - 1e-9)  # the plant state at the frame's instant
    expected = trace["w/engine"][idx] * 60.0 / (2.0 * np.pi)
    scale = codec.frame("ENG_1").message.get_signal_by_name("EngineSpeed").scale
    assert np.max(np.abs(rpm - expected)) <= scale  # within the signal's resolution


def test_golden_reference_build_and_a_run_scored_against_it(tmp_path: Path) -> None:
    """A golden per model; a run is scored against its own model's and fails off its tube;
    without one of its own, against the acausal reference's, which the causal model leaves
    where E fills (the paper's point): a failure, or with --report-only a report."""
    golden = tmp_path / "golden"
    scen = str(ROOT / "scenarios" / "paper_n12.toml")
    # -j 2: the build runs in a worker process of the session's executors
    res = CliRunner().invoke(app, ["reference", "build", scen, "-j", "2", "--out", str(golden)])
    assert res.exit_code == 0, res.output
    for model in ("acausal", "causal"):
        path = golden / model / "paper_n12.npz"
        assert f"paper_n12 ({model}) -> {path}" in res.stderr
        prov = json.loads(path.with_suffix(".json").read_text())
        assert prov["model"] == model and len(prov["parameters_sha256"]) == 64
    assert (
        json.loads((golden / "acausal" / "paper_n12.json").read_text())["solver"]["method"] == "BDF"
    )
    for model in ("acausal", "causal"):  # each against its own: the storage quantum (1 mbar)
        out = tmp_path / model
        args = ["run", scen, "--model", model, "--against", str(golden), "--out", str(out)]
        assert CliRunner().invoke(app, args).exit_code == 0
        against = json.loads((out / "summary.json").read_text())["scenarios"][0]["against"]
        assert against["parameters_match"] and against["golden_model"] == model
        sig = against["signals"]
        assert all(s["max"] <= 0.0005 + 1e-9 for s in sig.values() if s["unit"] == "bar")
        assert all(s["tube_ok"] for s in sig.values())
    shutil.rmtree(golden / "causal")  # only the reference's left
    out = tmp_path / "off"
    args = ["run", scen, "--model", "causal", "--against", str(golden), "--out", str(out)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 1, res.output
    entry = json.loads((out / "summary.json").read_text())["scenarios"][0]
    sig = entry["against"]["signals"]
    assert entry["verdict"] == "fail" and entry["against"]["golden_model"] == "acausal"
    assert not sig["p/A"]["tube_ok"] and 3.0 < sig["p/A"]["t_max"] < 3.2
    assert sig["p/A"]["violations"] and sig["p/A"]["max"] > 0.5
    assert any(f.startswith("p/A leaves the golden trace's tube (acausal model): ")
               for f in entry["failures"])  # fmt: skip
    assert "golden trace of the acausal model" in (out / "report.html").read_text()
    res = CliRunner().invoke(app, [*args[:-1], str(tmp_path / "off2"), "--report-only"])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(app, ["run", scen, "--against", str(tmp_path / "none")])
    assert res.exit_code == 2 and "--against: no folder" in res.stderr


def test_golden_encoding_round_trips_within_half_a_quantum() -> None:
    import numpy as np

    from gbtest.scoring.golden import QUANTA, decode, encode

    rng = np.random.default_rng(1)
    t = np.arange(1, 5001) * 1e-3
    trace = {"t": t, "p/A": 1e5 * (5.0 + rng.normal(size=t.size)), "w/IN": 300.0 * np.sin(t),
             "gear/actual": np.where(t % 1.0 < 0.1, np.nan, np.floor(t))}  # fmt: skip
    back = decode(encode(trace))
    assert np.max(np.abs(back["t"] - t)) <= QUANTA["t"] / 2
    assert np.max(np.abs(back["p/A"] - trace["p/A"])) <= QUANTA["p/"] / 2 + 1e-6
    assert np.max(np.abs(back["w/IN"] - trace["w/IN"])) <= QUANTA["w/"] / 2 + 1e-9
    assert np.array_equal(back["gear/actual"], trace["gear/actual"], equal_nan=True)


def test_rerun_recording_holds_the_traced_pressures_and_the_events(tmp_path: Path) -> None:
    import numpy as np

    from gbtest.report.rerun import read_scalars, read_text
    from gbtest.trace import load_trace

    out = tmp_path / "r"
    scen = str(ROOT / "scenarios" / "faults" / "can_engine_timeout.toml")
    assert CliRunner().invoke(app, ["run", scen, "--rerun", "--out", str(out)]).exit_code == 0
    rrd = out / "rerun" / "can_engine_timeout.rrd"
    entry = json.loads((out / "summary.json").read_text())["scenarios"][0]
    trace = load_trace(out / entry["trace"])
    logged = read_scalars(rrd)
    for element in ("line", "A", "E", "B"):
        t, v = logged[f"/pressure/{element}"]
        assert np.max(np.abs(t - trace["t"])) < 1.5e-9  # the timeline is in whole ns
        assert np.array_equal(v, trace[f"p/{element}"])  # exactly what the trace holds
    assert {"/speed/engine", "/torque/E", "/mode/A", "/gear/actual", "/vehicle/v"} <= set(logged)
    events = read_text(rrd, "/events")
    assert "FAULT can.timeout on ENG_1 on" in events and "EMERGENCY program entered" in events
    assert any(e.startswith("shift 1->2 commanded") for e in events)
    frames = read_text(rrd, "/can")
    assert any(f.startswith("tx ENG_1") for f in frames) and any(
        "rx EGS_ACT_1" in f for f in frames
    )
    res = CliRunner().invoke(app, ["view", str(tmp_path / "r"), "no_such_scenario"])
    assert res.exit_code == 2 and "no rerun recording" in res.stderr


def test_an_interrupted_run_keeps_the_reports_of_the_finished_scenarios(tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "r"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gbtest.cli", "run", str(ROOT / "scenarios"), "--out", str(out)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=interruptible,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        summary = out / "summary.json"
        if summary.is_file() and len(json.loads(summary.read_text())["scenarios"]) >= 2:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    entries = json.loads((out / "summary.json").read_text())["scenarios"]
    assert 2 <= len(entries) < 29
    assert all((out / e["trace"]).is_file() for e in entries)
    assert (out / "report.html").is_file() and (out / "junit.xml").is_file()


def test_gbtest_diff_shows_where_two_runs_differ(tmp_path: Path) -> None:
    scen = str(ROOT / "scenarios" / "paper_n12.toml")
    for model in ("acausal", "causal"):
        args = ["run", scen, "--model", model, "--out", str(tmp_path / model)]
        assert CliRunner().invoke(app, args).exit_code == 0
    res = CliRunner().invoke(
        app, ["diff", str(tmp_path / "acausal"), str(tmp_path / "causal"), "--json"]
    )
    assert res.exit_code == 1, res.output  # a signal left the tube
    sig = json.loads(res.stdout)["scenarios"]["paper_n12"]
    assert 3.0 < sig["p/A"]["t_max"] < 3.2 and not sig["p/A"]["tube_ok"]  # the dip of p_A
    assert sig["p/C"]["max"] < 1e-9  # C is not used on the way N->1->2: no difference
    table = CliRunner().invoke(app, ["diff", str(tmp_path / "acausal"), str(tmp_path / "causal")])
    assert table.exit_code == 1
    row = next(ln for ln in table.stdout.splitlines() if " w/engine " in ln)
    assert row.endswith(" rpm")  # speeds in rpm, as the report shows them
    rpm = float(row.split()[3])  # its max, against the JSON's rad/s
    w = json.loads(res.stdout)["scenarios"]["paper_n12"]["w/engine"]["max"]
    assert rpm == pytest.approx(w * 60.0 / (2.0 * np.pi), rel=1e-3)
    same = CliRunner().invoke(
        app, ["diff", str(tmp_path / "causal"), str(tmp_path / "causal"), "--json"]
    )
    assert same.exit_code == 0
    assert all(d["max"] == 0.0 for d in json.loads(same.stdout)["scenarios"]["paper_n12"].values())
    res = CliRunner().invoke(
        app, ["diff", str(tmp_path / "causal"), str(tmp_path), "--p-tol", "-1"]
    )
    assert res.exit_code == 2
    assert res.stderr == "gbtest: error: --p-tol: expected a pressure >= 0 bar, got -1\n"


def test_traces_and_can_logs_as_mf4_that_asammdf_and_python_can_read(tmp_path: Path) -> None:
    """The MF4 trace read by asammdf itself: signal names as gbtest's, SI units, the NPZ's
    samples and time base, the run's metadata in the header; the CAN log's MF4 by
    python-can's MF4 reader, the BLF's frames. A run with MF4 traces only is reported,
    diffed and scored by gbtest's own commands."""
    import can
    from asammdf import MDF

    from gbtest.trace import load_trace
    from gbtest.trace_mf4 import mf4_metadata

    scen = str(ROOT / "scenarios" / "paper_n12_closed_loop.toml")
    out = tmp_path / "both"
    res = CliRunner().invoke(app, ["run", scen, "--can-log", "all", "--out", str(out)])
    assert res.exit_code == 0, res.output
    entry = json.loads((out / "summary.json").read_text())["scenarios"][0]
    assert set(entry["trace_files"]) == {"npz", "mf4"} and entry["trace"].endswith(".npz")
    npz = load_trace(out / entry["trace_files"]["npz"])
    with MDF(out / entry["trace_files"]["mf4"]) as mdf:
        p_a, w = mdf.get("p/A"), mdf.get("w/turbine")
        assert (p_a.unit, w.unit) == ("Pa", "rad/s") and "pressure" in p_a.comment
        assert np.array_equal(p_a.timestamps, npz["t"]) and np.array_equal(p_a.samples, npz["p/A"])
        assert len(mdf.channels_db) >= len(npz)  # every signal (and the time base)
    meta = mf4_metadata(out / entry["trace_files"]["mf4"])
    assert meta["scenario"] == "paper_n12_closed_loop" and meta["model"] == "causal"
    assert meta["id"] == entry["id"] and meta["verdict"] == "pass"
    blf = list(can.BLFReader(str(out / entry["can_log"]["blf"])))
    mf4 = list(can.MF4Reader(str(out / entry["can_log"]["mf4"])))
    assert [(m.arbitration_id, bytes(m.data)) for m in mf4] == [
        (m.arbitration_id, bytes(m.data)) for m in blf
    ]
    only = tmp_path / "mf4"
    args = ["run", scen, "--trace-format", "mf4", "--out", str(only)]
    assert CliRunner().invoke(app, args).exit_code == 0
    entry = json.loads((only / "summary.json").read_text())["scenarios"][0]
    assert entry["trace"].endswith(".mf4") and not list((only / "traces").glob("*.npz"))
    assert CliRunner().invoke(app, ["report", str(only)]).exit_code == 0
    assert "<svg" in (only / "report.html").read_text()
    same = CliRunner().invoke(app, ["diff", str(out), str(only), "--json"])
    assert same.exit_code == 0, same.output  # the same run, read from NPZ and from MF4
    assert all(d["max"] == 0.0 for d in
               json.loads(same.stdout)["scenarios"]["paper_n12_closed_loop"].values())  # fmt: skip
