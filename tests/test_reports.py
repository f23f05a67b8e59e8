"""Reports of a run: junit.xml as a JUnit consumer reads it, its counts those of summary.json."""

from __future__ import annotations

import json
from pathlib import Path

from conftest import ROOT
from junitparser import Error, Failure, JUnitXml, Skipped
from typer.testing import CliRunner

from gbtest.cli import app


def test_junit_xml_parses_and_matches_the_summary(tmp_path: Path) -> None:
    (tmp_path / "s").mkdir()
    for name in ("stall_test.toml", "paper_fig15_e_overfill.toml"):
        (tmp_path / "s" / name).write_text((ROOT / "scenarios" / name).read_text())
    failing = (ROOT / "scenarios" / "launch_1_2_by_hand.toml").read_text()
    (tmp_path / "s" / "late.toml").write_text(
        failing.replace('name = "launch_1_2_by_hand"', 'name = "late"').replace(
            "after = 3.0\nbefore = 3.4", "after = 4.0\nbefore = 4.5"
        )
    )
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
