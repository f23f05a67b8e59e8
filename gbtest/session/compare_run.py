"""``gbtest compare REFERENCE OTHER [SCENARIO]``: the options checked, the scenario loaded,
both models run on it (``session.compare``) and the traces, compare.json and the p_A/p_E
plot written."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gbtest.errors import InputError
from gbtest.plant.models import MODELS
from gbtest.report.summary import new_run_dir
from gbtest.scenario.load import load_scenario
from gbtest.scenario.model import Scenario
from gbtest.session.compare import ModelComparison, compare_models, write
from gbtest.session.options import check_tolerances

DEFAULT_SCENARIO = Path("scenarios/paper_n12.toml")
BAR = 1e5


@dataclass(frozen=True)
class Comparison:
    scenario: Scenario
    result: ModelComparison
    out: Path  # where its files are
    files: list[Path]  # written there


def run_comparison(
    reference: str,
    other: str,
    scenario: Path | None = None,
    out: Path | None = None,
    p_tol_bar: float = 0.3,
    time_tol_s: float = 0.01,
) -> Comparison:
    """Compare ``other`` with ``reference`` on the scenario (default: the paper's N-1-2)
    and write the files into ``out`` (default: a new compare- folder under reports/)."""
    for label, m in (("reference", reference), ("other", other)):
        if m not in MODELS:
            raise InputError("", label, f"{m!r} is no plant model; expected acausal or causal")
    # the time tolerance is also the comparison's grid step: it cannot be 0
    check_tolerances(p_tol_bar, time_tol_s, zero_time=False)
    sc = load_scenario(scenario if scenario is not None else DEFAULT_SCENARIO)
    if sc.model == "drivetrain":
        raise InputError(sc.file, "scenario.model", "compare needs a plant scenario")
    result = compare_models(sc, (reference, other), p_tol=p_tol_bar * BAR, time_tol=time_tol_s)
    folder = out if out is not None else new_run_dir(Path("reports"), "compare-")
    return Comparison(sc, result, folder, write(result, folder))
