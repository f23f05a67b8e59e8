"""`gbtest compare acausal causal`: one scenario on both formulations, and where they differ.

Both plants get the same inputs; the deviation of every shared signal is measured (RMS,
maximum, the window of the largest deviation, a tolerance tube with value and time
tolerance). The load-sharing effect the causal model cannot show is located in each model's
trace: every window where a pressure sags below its set point while an element fills
(``scoring.load_effect``), labelled with the filling element.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TypedDict

from gbtest.hydraulics.circuit import load_circuit
from gbtest.report.svgplot import subplots
from gbtest.run.runner import run_scenario
from gbtest.scenario.model import Scenario
from gbtest.schema import Json
from gbtest.scoring.deviation import SignalDeviation, compare_traces
from gbtest.scoring.expectations import settings
from gbtest.scoring.load_effect import Sag, fill_windows
from gbtest.trace import Trace, save_trace

BAR = 1e5

# Value tolerances by signal family (SI units); the time tolerance applies to all.
DEFAULT_TOLERANCES = {"p/": 0.3 * BAR, "x/": 0.1e-3, "w/": 2.0, "v/": 0.05, "a/": 0.3, "T/": 20.0}


def tolerance_for(signal: str, p_tol: float) -> float:
    if signal.startswith("p/"):
        return p_tol
    return next((v for k, v in DEFAULT_TOLERANCES.items() if signal.startswith(k)), 0.0)


def compared_signals(a: Trace, b: Trace) -> list[str]:
    prefixes = ("p/", "x/", "w/", "v/", "a/", "T/out")
    return sorted(k for k in a if k in b and k != "t" and k.startswith(prefixes))


class ModelComparison(TypedDict):
    """What ``compare_models`` measured: both traces, their deviations and the load effect
    found in each."""

    scenario: Scenario
    models: tuple[str, str]  # the reference first
    traces: dict[str, Trace]
    deviations: dict[str, SignalDeviation]
    load_effect: dict[str, list[Sag]]
    wall: dict[str, float]  # s, each model's run
    time_tol: float


def compare_models(
    sc: Scenario,
    models: tuple[str, str] = ("acausal", "causal"),
    p_tol: float = DEFAULT_TOLERANCES["p/"],
    time_tol: float = 0.01,
) -> ModelComparison:
    """Run both models and measure their deviations (the first model is the reference) and
    each one's load effect."""
    traces: dict[str, Trace] = {}
    wall: dict[str, float] = {}
    sags: dict[str, list[Sag]] = {}
    for m in models:
        # as `gbtest run --model` runs it: closed loop with its controller, faults, start
        t0 = time.perf_counter()
        run = run_scenario(sc, model=m)
        wall[m] = time.perf_counter() - t0
        traces[m], sags[m] = run.trace, run.load_effect
    ref, other = traces[models[0]], traces[models[1]]
    signals = compared_signals(ref, other)
    tols = {s: tolerance_for(s, p_tol) for s in signals}
    devs: dict[str, SignalDeviation] = compare_traces(
        ref, other, signals, value_tol=tols, time_tol=time_tol, dt=min(1e-3, time_tol),
        labels=models,
    )  # fmt: skip
    return {"scenario": sc, "models": models, "traces": traces, "deviations": devs,
            "load_effect": sags, "wall": wall, "time_tol": time_tol}  # fmt: skip


def to_json(result: ModelComparison) -> Json:
    sc: Scenario = result["scenario"]
    return {
        "scenario": sc.name,
        "file": sc.file,
        "reference": result["models"][0],
        "other": result["models"][1],
        "time_tol": result["time_tol"],
        "signals": {k: d.to_json() for k, d in result["deviations"].items()},
        "load_effect": {m: [d.to_json() for d in v] for m, v in result["load_effect"].items()},
        "wall_s": result["wall"],
    }


def write(result: ModelComparison, out: Path) -> list[Path]:
    """Both traces (NPZ), compare.json, and the paper's Figs. 13/14 (the pressures of the
    [compare] cylinders, p_A and p_E, of both models) as SVG, with the reference's fills of
    the [compare] filling cylinder shaded, where the gearbox has both cylinders."""
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for m, tr in result["traces"].items():
        files.append(save_trace(out / f"{m}.npz", tr))
    (out / "compare.json").write_text(json.dumps(to_json(result), indent=2))
    files.append(out / "compare.json")
    plot = settings()["compare"]
    held, filling = plot["dip_cylinder"], plot["filling"]
    sc = result["scenario"]
    circuit = load_circuit(sc.network, sc.parameters)
    if not {held, filling} <= {c.name for c in circuit.cylinders}:
        return files
    ref = result["traces"][result["models"][0]]
    shade = [
        (t0, t1, f"{filling} fills") for t0, t1 in fill_windows(ref, circuit.cylinder(filling))
    ]
    panels = []
    for cyl in (held, filling):
        series = [
            (f"p_{cyl} {m}", tr["t"], tr[f"p/{cyl}"] / BAR) for m, tr in result["traces"].items()
        ]
        panels.append(
            {"series": series, "ylabel": f"p_{cyl} / bar", "xlabel": "t / s", "shade": shade}
        )
    svg = subplots(panels, f"{result['scenario'].name}: {' vs '.join(result['models'])}")  # type: ignore[arg-type]
    path = out / f"p{held}_p{filling}.svg"  # pA_pE.svg on the reference gearbox
    path.write_text(svg)
    files.append(path)
    return files
