"""A paced run asks for the real-time settings, says once which it could not have, and
records what it ran with and its deadline statistics in summary.json."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gbtest.cli import app


def _short(tmp_path: Path, name: str) -> str:
    """A closed loop of one second: the virtual EGS holding N."""
    path = tmp_path / f"{name}.toml"
    path.write_text(
        f'[scenario]\nname = "{name}"\nmodel = "causal"\ncontroller = "virtual"\n'
        'duration = 1.0\n\n[inputs]\nselector = "N"\n\n[expect]\ngear_sequence = ["N"]\n'
    )
    return str(path)


def _realtime(out: Path) -> list[dict[str, object]]:
    return [e["realtime"] for e in json.loads((out / "summary.json").read_text())["scenarios"]]


def test_a_paced_run_records_its_settings_and_its_longest_stall(tmp_path: Path) -> None:
    out = tmp_path / "r"
    res = CliRunner().invoke(app, ["run", _short(tmp_path, "rt_a"), "--realtime",
                                   "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    (stats,) = _realtime(out)
    got = stats["settings"]
    assert isinstance(got, dict) and got["gc_frozen"] is True
    assert got["sched_fifo"] == 80 or got["refused"], got
    if len(os.sched_getaffinity(0)) > 1:
        assert got["cpu"] == max(os.sched_getaffinity(0))
    assert stats["steps"] == 1000 and 0.0 <= stats["max_lateness_at_s"] < 1.0  # type: ignore[operator]
    assert stats["can_frames_unsent"] == 0 and stats["can_frames_garbled"] == 0
    # what the host took of the loop's CPU in that second: known on Linux, never negative
    assert stats["steal_ms"] is None or 0.0 <= stats["steal_ms"] < 1000.0  # type: ignore[operator]
    off = tmp_path / "off"
    res = CliRunner().invoke(app, ["run", _short(tmp_path, "rt_a"), "--realtime", "--rt-off",
                                   "--out", str(off)])  # fmt: skip
    assert res.exit_code == 0, res.output
    (stats,) = _realtime(off)
    assert stats["settings"] == {"sched_fifo": 0, "cpu": None, "mlockall": False,
                                 "gc_frozen": False, "refused": []}  # fmt: skip


def test_settings_the_process_may_not_have_are_said_once_and_left_out(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def refuse(*_: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    out = tmp_path / "r"
    res = CliRunner().invoke(app, ["run", _short(tmp_path, "rt_a"), _short(tmp_path, "rt_b"),
                                   "--realtime", "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    said = [line for line in res.stderr.splitlines() if "real-time settings left out" in line]
    assert said == ["gbtest: real-time settings left out: SCHED_FIFO priority 80: not "
                    "permitted (needs CAP_SYS_NICE, or an rtprio limit in "
                    "/etc/security/limits.conf)"], res.stderr  # fmt: skip
    assert all(s["settings"]["sched_fifo"] == 0 for s in _realtime(out))  # type: ignore[index]


def test_the_settings_of_a_run_that_is_not_paced_are_refused(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["run", _short(tmp_path, "rt_a"), "--cpu", "0"])
    assert res.exit_code == 2
    assert "--rt-priority/--cpu/--rt-off: applies to none of the selected scenarios" in res.stderr
    res = CliRunner().invoke(app, ["run", _short(tmp_path, "rt_a"), "--realtime",
                                   "--rt-priority", "120"])  # fmt: skip
    assert res.exit_code == 2 and "--rt-priority: expected 0 (off) to 99, got 120" in res.stderr
