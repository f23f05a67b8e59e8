"""``gbtest diff``: two run folders compared scenario by scenario (hardware against virtual
EGS, causal against acausal, before against after): each common scenario's trace in run B
scored against run A's as against a golden trace (``scoring.golden.score``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TypedDict

from gbtest.errors import InputError
from gbtest.paths import is_file
from gbtest.scenario.ids import parameter_hash
from gbtest.schema import Json
from gbtest.scoring.golden import score
from gbtest.scoring.signals import recorded_sets
from gbtest.session.options import check_tolerances
from gbtest.trace import load_trace


def _entries(run: Path) -> dict[str, Json]:
    """The run's summary entries that have a trace, by scenario name."""
    path = run / "summary.json"
    if not is_file(path):
        raise InputError(str(run), "", "no summary.json: not a gbtest run folder")
    doc = json.loads(path.read_text())
    return {e["name"]: e for e in doc["scenarios"] if e.get("trace")}


class RunDiff(TypedDict):
    reference: str  # run A's folder
    other: str
    scenarios: dict[str, dict[str, Json]]  # by scenario and signal: as GoldenScore's signals


def diff_runs(
    run_a: Path, run_b: Path, p_tol_bar: float = 0.3, time_tol_s: float = 0.01
) -> RunDiff:
    """Deviations, scenario by scenario, of run B's traces from run A's (the reference)."""
    check_tolerances(p_tol_bar, time_tol_s)
    a, b = _entries(run_a), _entries(run_b)
    common = [n for n in a if n in b]
    if not common:
        raise InputError(str(run_b), "", f"no scenario in common with {run_a}")
    scenarios: dict[str, dict[str, Json]] = {}
    out: RunDiff = {"reference": str(run_a), "other": str(run_b), "scenarios": scenarios}
    # a run folder records no parameter hash: run A stands for a golden trace of these ones
    prov = {"parameters_sha256": parameter_hash(), "built": None}
    for name in common:
        ta = load_trace(run_a / str(a[name]["trace"]))  # a path relative to the run folder
        tb = load_trace(run_b / str(b[name]["trace"]))
        scored = recorded_sets(a[name]).scored
        scenarios[name] = score(tb, ta, prov, p_tol_bar, time_tol_s, scored)["signals"]
    return out
