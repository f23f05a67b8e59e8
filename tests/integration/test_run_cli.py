"""`gbtest run`: verdicts, summary.json, exit codes, and bad scenario files."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from support import ROOT
from typer.testing import CliRunner

from gbtest.cli import app
from gbtest.trace import load_trace

LAUNCH = (ROOT / "scenarios" / "launch_1_2_by_hand.toml").read_text()


def _run(*args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(app, ["run", *args])
    return res.exit_code, res.stdout, res.stderr


def test_scenario_library_passes_and_writes_summary(tmp_path: Path) -> None:
    code, out, _ = _run(str(ROOT / "scenarios"), "-j", "2", "--out", str(tmp_path))
    assert code == 0, out
    summary = json.loads((tmp_path / "summary.json").read_text())
    by_name = {s["name"]: s for s in summary["scenarios"]}
    launch = by_name["launch_1_2_by_hand"]
    assert launch["verdict"] == "pass"
    assert launch["gear_sequence"] == ["1", "2"]
    assert launch["emergency"] is None
    trace = load_trace(tmp_path / launch["trace"])
    assert {"t", "w/engine", "mode/E", "tau/A", "gear/actual", "v/vehicle"} <= set(trace)
    assert trace["gear/actual"][-1] == 2.0
    # the load effect, found in closed loop on the acausal reference and labelled ...
    load = by_name["paper_n12_load_effect"]
    assert load["verdict"] == "pass" and load["model"] == "acausal"
    assert {("p/A", "E"), ("p/line", "A")} <= {
        (s["signal"], s["filling"]) for s in load["load_effect"]
    }
    assert "Load effect: pressures that fell below" in (tmp_path / "report.html").read_text()
    # ... and absent from the causal model's runs, whose line holds whatever flows
    assert by_name["paper_n12_closed_loop"]["load_effect"] == []


def test_the_load_effect_scenario_fails_on_the_causal_model(tmp_path: Path) -> None:
    scen = str(ROOT / "scenarios" / "paper_n12_load_effect.toml")
    code, out, _ = _run(scen, "--model", "causal", "--out", str(tmp_path))
    assert code == 1
    assert "load effect: p/A expected to sag at least 0.50 bar while E fills" in out


def test_failed_expectation_exits_1_and_names_it(tmp_path: Path) -> None:
    sc = tmp_path / "late.toml"
    sc.write_text(LAUNCH.replace("after = 3.0\nbefore = 3.4", "after = 4.0\nbefore = 4.5"))
    code, out, _ = _run(str(sc), "--out", str(tmp_path / "r"))
    assert code == 1
    assert re.search(r"FF -> forward expected in \[4, 4\.5\] s, seen 3\.\d+ s", out), out


def test_xfail_scenario_counts_as_expected_failure(tmp_path: Path) -> None:
    sc = tmp_path / "xf.toml"
    text = LAUNCH.replace("duration = 5.0", 'duration = 5.0\nxfail = "demonstrates a limit"')
    sc.write_text(text.replace('gear_sequence = ["1", "2"]', 'gear_sequence = ["1", "3"]'))
    code, out, _ = _run(str(sc), "--out", str(tmp_path / "r"))
    assert code == 0, out
    assert "xfail" in out


BAD = {
    "no_scenario_table": ("[inputs]\npedal = 1\n", "scenario: missing the [scenario] table"),
    "unknown_model": (
        LAUNCH.replace('model = "drivetrain"', 'model = "quantum"'),
        "scenario.model: expected one of",
    ),
    "unknown_network": (
        LAUNCH.replace("powertrain/e39_540i.toml", "powertrain/x.toml"),
        "scenario.network: no network file",
    ),
    "bad_mode": (LAUNCH.replace('to = "forward"', 'to = "open"'), "expect.event[0].to"),
    "window_outside_run": (
        LAUNCH.replace("before = 3.4", "before = 9.0"),
        "expect.event[0]: time window [3, 9] s must lie within the run [0, 5] s",
    ),
    "unknown_element": (LAUNCH.replace('element = "FF"', 'element = "G"'), "unknown element 'G'"),
    "unknown_signal": (
        LAUNCH.replace('signal = "v/vehicle"', 'signal = "v/car"'),
        "expect.limit[0].signal: unknown signal 'v/car'",
    ),
    "typo_field": (LAUNCH.replace("duration = 5.0", "durration = 5.0"), "scenario.durration"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_one_line_and_the_others_still_run(case: str, tmp_path: Path) -> None:
    text, message = BAD[case]
    (tmp_path / "a_bad.toml").write_text(text)
    (tmp_path / "b_good.toml").write_text((ROOT / "scenarios" / "stall_test.toml").read_text())
    code, out, err = _run(str(tmp_path), "--out", str(tmp_path / "r"))
    assert code == 2
    errors = [ln for ln in err.splitlines() if ln.startswith("gbtest: error:")]
    assert len(errors) == 1 and "a_bad.toml" in errors[0] and message in errors[0], err
    assert "Traceback" not in out + err
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert {s["name"]: s["verdict"] for s in summary["scenarios"]}["stall_test"] == "pass"


def test_no_such_path() -> None:
    code, _, err = _run("scenarios/does_not_exist/")
    assert code == 2
    assert "no such scenario file or folder" in err


def test_check_and_list_and_parallel_run(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["check", str(ROOT / "scenarios")])
    assert res.exit_code == 0 and "0 bad" in res.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text(LAUNCH.replace("duration = 5.0", "duration = -1.0"))
    res = CliRunner().invoke(app, ["check", str(bad)])
    assert res.exit_code == 2 and "scenario.duration: expected a duration > 0 s" in res.stderr
    res = CliRunner().invoke(app, ["list"])
    assert res.exit_code == 0 and "paper_n12_closed_loop" in res.stdout and "[xfail]" in res.stdout
    serial = tmp_path / "serial"
    parallel = tmp_path / "parallel"
    scen = [str(ROOT / "scenarios" / n) for n in ("stall_test.toml", "paper_n12.toml")]
    assert CliRunner().invoke(app, ["run", *scen, "--out", str(serial)]).exit_code == 0
    assert CliRunner().invoke(app, ["run", *scen, "-j", "2", "--out", str(parallel)]).exit_code == 0
    a = json.loads((serial / "summary.json").read_text())["scenarios"]
    b = json.loads((parallel / "summary.json").read_text())["scenarios"]
    assert [(s["name"], s["verdict"], s["gear_sequence"], s["events"]) for s in a] == [
        (s["name"], s["verdict"], s["gear_sequence"], s["events"]) for s in b
    ]


def test_resume_runs_only_what_the_folder_lacks(tmp_path: Path) -> None:
    out = tmp_path / "r"
    stall, paper = (str(ROOT / "scenarios" / n) for n in ("stall_test.toml", "paper_n12.toml"))
    assert CliRunner().invoke(app, ["run", stall, "--out", str(out)]).exit_code == 0
    first = json.loads((out / "summary.json").read_text())["scenarios"][0]
    assert len(first["id"]) == 16
    res = CliRunner().invoke(app, ["run", stall, paper, "--out", str(out), "--resume"])
    assert res.exit_code == 0, res.output
    assert "resuming: 1 kept, 1 to run" in res.stderr
    assert "[1/1] pass  paper_n12" in res.stderr and "stall_test" not in res.stderr
    entries = json.loads((out / "summary.json").read_text())["scenarios"]
    assert [e["name"] for e in entries] == ["stall_test", "paper_n12"]  # the file order
    assert entries[0] == first  # kept as it was
    # what a resumed run does not select stays as it was
    res = CliRunner().invoke(
        app, ["run", paper, "--out", str(out), "--resume", "--model", "acausal"]
    )
    assert "resuming: 0 kept, 1 to run" in res.stderr  # another model: another id, run again
    entries = json.loads((out / "summary.json").read_text())["scenarios"]
    assert [(e["name"], e["model"]) for e in entries] == [("paper_n12", "acausal"),
                                                          ("stall_test", "drivetrain")]  # fmt: skip
    # other inputs, other id: a changed seed runs it again
    res = CliRunner().invoke(app, ["run", stall, "--out", str(out), "--resume", "--seed", "5"])
    assert "resuming: 0 kept, 1 to run" in res.stderr and "[1/1] pass  stall_test" in res.stderr
    res = CliRunner().invoke(app, ["run", stall, "--resume"])
    assert res.exit_code == 2 and "--resume: name the run folder" in res.stderr


def test_a_failed_limit_is_told_in_the_units_the_scenario_wrote(tmp_path: Path) -> None:
    text = (ROOT / "scenarios" / "paper_n12.toml").read_text()
    text += (
        '\n[[expect.limit]]\nsignal = "p/E"\nmax_bar = 8.0\nafter = 3.0\n'
        '\n[[expect.limit]]\nsignal = "w/engine"\nmax = 100.0\n'
    )
    sc = tmp_path / "units.toml"
    sc.write_text(text)
    code, _, _ = _run(str(sc), "--out", str(tmp_path / "r"))
    assert code == 1
    failures = json.loads((tmp_path / "r" / "summary.json").read_text())["scenarios"][0]
    got = "; ".join(failures["failures"])
    assert re.search(r"p/E = \d+\.\d* bar at \d\.\d{3} s exceeds max 8 bar", got), got
    assert re.search(r"w/engine = \d+\.?\d* rad/s at \d+\.\d{3} s exceeds max 100 rad/s", got), got
    assert re.search(r"\|jerk\| = \d+\.?\d* m/s³ at .* exceeds max 30 m/s³", got) is None  # passes


def test_m_lf_and_maxfail_select_and_stop_as_pytest_does(tmp_path: Path) -> None:
    """Three scenarios, two failing; -m picks by whole tags, --lf re-runs the failures of
    the newest run beside --out, -x stops after the first failure."""
    lib = tmp_path / "lib"
    lib.mkdir()
    late = LAUNCH.replace("after = 3.0\nbefore = 3.4", "after = 4.0\nbefore = 4.5")
    for name, text in (("ok", LAUNCH), ("late_a", late), ("late_b", late)):
        body = text.replace('name = "launch_1_2_by_hand"', f'name = "{name}"')
        body = body.replace("tags = [", f'tags = ["{name}", ')
        (lib / f"{name}.toml").write_text(body)
    runs = tmp_path / "runs"

    def names(out: Path) -> list[str]:
        return [e["name"] for e in json.loads((out / "summary.json").read_text())["scenarios"]]

    code, _, _ = _run(str(lib), "--out", str(runs / "1"))
    assert code == 1 and names(runs / "1") == ["late_a", "late_b", "ok"]
    code, _, _ = _run(str(lib), "-m", "late_a or ok", "--out", str(runs / "2"))
    assert code == 1 and names(runs / "2") == ["late_a", "ok"]
    res = CliRunner().invoke(app, ["run", str(lib), "--lf", "--out", str(runs / "3")])
    assert res.exit_code == 1 and names(runs / "3") == ["late_a"]  # run 2 is the newest
    assert f"gbtest: --lf: {runs / '2'}: 1 failed" in res.stderr
    res = CliRunner().invoke(app, ["run", str(lib), "-x", "--out", str(runs / "4")])
    assert res.exit_code == 1 and names(runs / "4") == ["late_a"]
    assert "stopped after 1 failed (--maxfail 1): 2 not run" in res.stderr
    res = CliRunner().invoke(app, ["run", str(lib), "-m", "late", "--out", str(runs / "5")])
    assert res.exit_code == 2 and "-m 'late': selects none of the 3 scenarios" in res.stderr
