"""The reference build on the session's executors: a golden trace per plant scenario, one
error line per scenario that fails, and exit code 2 on any failure."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from support import ROOT

from gbtest.errors import GbtestError, InputError
from gbtest.scenario.load import load_scenario
from gbtest.scoring import golden
from gbtest.session import build
from gbtest.session.build import BuildTask, Built, build_references, build_task

PAPER = ROOT / "scenarios" / "paper_n12.toml"


def test_drivetrain_scenarios_have_no_golden_trace_and_a_bad_file_fails_the_build(
    tmp_path: Path,
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario]\nname = 1\n")
    refused: list[tuple[Path, GbtestError]] = []
    built: list[Built] = []
    stall = str(ROOT / "scenarios" / "stall_test.toml")
    report = build_references([str(bad), stall], tmp_path / "g", 1,
                              lambda f, e: refused.append((f, e)), built.append)  # fmt: skip
    assert [f for f, _ in refused] == [bad] and built == []
    assert report.count == 0 and report.exit_code == 2
    report = build_references([stall], tmp_path / "g", 1, lambda f, e: None, built.append)
    assert report.count == 0 and report.exit_code == 0 and not (tmp_path / "g").exists()


def _fake_run(sc: Any, model: str) -> Any:
    t = np.arange(1, 101) * 1e-3
    assert model == "acausal"
    return SimpleNamespace(trace={"t": t, "p/A": 4e5 + 1e5 * t}, stats={"steps": 12})


def test_a_build_stores_the_trace_and_its_provenance(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(build, "run_scenario", _fake_run)
    sc = load_scenario(PAPER)
    outcome = build_task(BuildTask(0, sc, tmp_path, "acausal"))
    assert outcome.error is None and outcome.result == tmp_path / "acausal" / "paper_n12.npz"
    found = golden.load(tmp_path, "paper_n12", "causal")  # none of its own: the reference's
    assert found is not None
    trace, prov = found
    assert np.max(np.abs(trace["p/A"] - (4e5 + 1e5 * trace["t"]))) <= golden.QUANTA["p/"] / 2
    assert prov["model"] == "acausal" and prov["solver_stats"] == {"steps": 12}


@pytest.mark.parametrize(
    "raised,message,code",
    [
        (InputError("x.toml", "scenario.network", "no network file"),
         "x.toml: scenario.network: no network file", 2),
        (RuntimeError("boom"), "paper_n12.toml: internal error: RuntimeError: boom", 1),
    ],
)  # fmt: skip
def test_a_failed_build_is_its_error_ready_to_travel(
    raised: Exception, message: str, code: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def failing(sc: Any, model: str) -> Any:
        raise raised

    monkeypatch.setattr(build, "run_scenario", failing)
    outcome = build_task(BuildTask(3, load_scenario(PAPER), tmp_path, "acausal"))
    assert outcome.index == 3 and outcome.result is None and outcome.error is not None
    assert str(outcome.error).endswith(message) and outcome.error.exit_code == code
    assert not isinstance(outcome.error, InputError)  # its constructor would not unpickle
