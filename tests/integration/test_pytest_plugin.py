"""pytest's face of gbtest (gbtest/pytest_plugin.py): scenario files collected and run as
test items, with pytest's own selection, reruns, xdist and JUnit, read back with
junitparser."""

from __future__ import annotations

import importlib.metadata
import os
import subprocess
import sys
from pathlib import Path

from junitparser import Error, Failure, JUnitXml, Properties, Property, Skipped
from support import ROOT

from gbtest.session.selection import load_files, scenario_files

STALL = (ROOT / "scenarios" / "stall_test.toml").read_text()


def _plugin_args() -> list[str]:
    """``-p`` where the entry point is not installed (a checkout on PYTHONPATH); an
    installed gbtest's pytest11 entry point loads the plugin by itself."""
    installed = any(e.value == "gbtest.pytest_plugin"
                    for e in importlib.metadata.entry_points(group="pytest11"))  # fmt: skip
    return [] if installed else ["-p", "gbtest.pytest_plugin"]


def _pytest(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:randomly", *_plugin_args(), *args],
        cwd=cwd, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip


def _project(tmp_path: Path) -> Path:
    """A folder of scenarios: one passes, one fails a limit, one is bad."""
    folder = tmp_path / "scen"
    folder.mkdir()
    (folder / "a_stall.toml").write_text(STALL)
    tight = STALL.replace('name = "stall_test"', 'name = "stall_tight"').replace(
        "max = 261.8", 'max = 100.0\nid = "REQ-STALL-1"'
    )
    (folder / "b_tight.toml").write_text(tight)
    (folder / "c_bad.toml").write_text('[scenario]\nname = "bad"\nduration = "long"\n')
    return folder


def test_collect_only_lists_every_variant_of_the_scenario_files() -> None:
    done = _pytest("--collect-only", "-q", "scenarios/", "sweeps/fill_pressure_E.toml")
    assert done.returncode == 0, done.stdout + done.stderr
    ids = [line for line in done.stdout.splitlines() if "::" in line]
    files = scenario_files(["scenarios/", "sweeps/fill_pressure_E.toml"])
    names = [v.scenario.name for v in load_files([ROOT / f for f in files]).variants]
    assert [i.split("::", 1)[1] for i in ids] == names
    assert "scenarios/paper_n12.toml::paper_n12" in ids
    assert "sweeps/fill_pressure_E.toml::fig15_upshift_1_2[fast_s=0.14,fast_bar=12.0]" in ids


def test_tags_are_markers_and_k_matches_names_and_ids() -> None:
    done = _pytest("--collect-only", "-q", "-m", "converter and drivetrain", "scenarios/")
    assert [x for x in done.stdout.splitlines() if "::" in x] == [
        "scenarios/stall_test.toml::stall_test"
    ], done.stdout + done.stderr
    assert "PytestUnknownMarkWarning" not in done.stdout + done.stderr
    done = _pytest("--collect-only", "-q", "-k", "paper_n12 and not closed", "scenarios/")
    picked = [x.split("::")[1] for x in done.stdout.splitlines() if "::" in x]
    assert picked and all("paper_n12" in p and "closed" not in p for p in picked), picked


def test_the_projects_own_testpaths_collect_no_scenario() -> None:
    """A run of pytest with no paths (its testpaths) collects the tests, not TOML files:
    the fixtures under tests/ are scenario files too."""
    done = _pytest("--collect-only", "-q", "tests/unit/test_layout.py", "tests/fixtures")
    lines = [x for x in done.stdout.splitlines() if "::" in x]
    # named on the command line, the fixture scenario is collected; its neighbours are not
    assert any(x.startswith("tests/fixtures/simpson3/upshift_1_2.toml::") for x in lines), lines
    assert not any("calibration.toml" in x or "gearbox.toml" in x for x in lines)


def test_a_run_reports_failure_reasons_and_bad_files_without_tracebacks(tmp_path: Path) -> None:
    folder = _project(tmp_path)
    # as pytest does with any file that fails to collect: nothing runs, exit 2
    stopped = _pytest(str(folder), cwd=tmp_path)
    assert stopped.returncode == 2 and "Traceback" not in stopped.stdout
    assert "scen/c_bad.toml: scenario.duration: expected a number" in stopped.stdout
    xml, out = tmp_path / "junit.xml", tmp_path / "run"
    done = _pytest(str(folder), "--continue-on-collection-errors", f"--junitxml={xml}",
                   "--gbtest-out", str(out), "--durations=3", cwd=tmp_path)  # fmt: skip
    text = done.stdout + done.stderr
    assert done.returncode == 1, text
    assert "1 failed, 1 passed, 1 error" in text
    assert "w/engine = " in text and "rad/s at 2.500 s exceeds max 100 rad/s" in text
    assert "c_bad.toml" in text and "scenario.duration" in text
    assert "Traceback" not in text and "gbtest/" not in text.replace(str(tmp_path), "")
    assert "slowest 3 durations" in text
    cases = {c.name: c for suite in JUnitXml.fromfile(str(xml)) for c in suite}
    tight = cases["stall_tight"]
    assert isinstance(tight.result[0], Failure) and "exceeds max" in tight.result[0].message
    props = {p.name: p.value for ps in tight.iterchildren(Properties)
             for p in ps.iterchildren(Property)}  # fmt: skip
    assert props["verdict"] == "fail" and props["model"] == "drivetrain" and len(props["id"]) == 16
    assert props["requirements"] == "REQ-STALL-1" and props["requirement REQ-STALL-1"] == "fail"
    assert not cases["stall_test"].result
    assert any(isinstance(r, Error) for c in cases.values() for r in c.result)
    # the run folder, as gbtest run --out writes it
    assert (out / "summary.json").is_file() and (out / "report.html").is_file()
    assert (out / "traces" / "stall_tight.npz").is_file()


def test_last_failed_and_exitfirst_work_as_in_any_pytest_run(tmp_path: Path) -> None:
    folder = _project(tmp_path)
    (folder / "c_bad.toml").unlink()
    _pytest(str(folder), cwd=tmp_path)
    again = _pytest(str(folder), "--lf", cwd=tmp_path)
    assert "rerun previous 1 failure" in again.stdout, again.stdout
    assert "= 1 failed in" in again.stdout and "stall_tight" in again.stdout
    first = _pytest("-x", "-q", "-p", "no:cacheprovider", str(folder / "b_tight.toml"),
                    str(folder / "a_stall.toml"), cwd=tmp_path)  # fmt: skip
    assert "1 failed" in first.stdout and "passed" not in first.stdout, first.stdout


def test_expected_failures_are_xfailed_and_xdist_runs_the_items(tmp_path: Path) -> None:
    xml = tmp_path / "junit.xml"
    done = _pytest("-n", "2", "scenarios/stall_test.toml", "scenarios/paper_fig15_e_overfill.toml",
                   f"--junitxml={xml}")  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert "1 passed, 1 xfailed" in done.stdout
    cases = {c.name: c for suite in JUnitXml.fromfile(str(xml)) for c in suite}
    skipped = cases["paper_fig15_e_overfill"].result[0]
    assert isinstance(skipped, Skipped) and "p/E" in skipped.message
