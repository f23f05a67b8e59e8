"""`gbtest compare acausal causal`: one scenario on both formulations, and where they differ.

Both plants get the same inputs; the deviation of every shared signal is measured (RMS,
maximum, the window of the largest deviation, a tolerance tube with value and time
tolerance). The load-sharing effect the causal model cannot show is measured directly: the
dip of p_A while another cylinder strokes (its piston between the back stop and the pack).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TypedDict

import numpy as np

from gbtest.hydraulics.circuit import load_circuit
from gbtest.report.svgplot import subplots
from gbtest.run.runner import run_scenario
from gbtest.scenario.model import Scenario
from gbtest.schema import Json
from gbtest.scoring.deviation import SignalDeviation, compare_traces
from gbtest.scoring.expectations import settings
from gbtest.trace import Trace, save_trace

BAR = 1e5

# Value tolerances by signal family (SI units); the time tolerance applies to all.
DEFAULT_TOLERANCES = {"p/": 0.3 * BAR, "x/": 0.1e-3, "w/": 2.0, "v/": 0.05, "a/": 0.3, "T/": 20.0}


@dataclass
class Dip:
    """A pressure dip of one cylinder while another fills."""

    cylinder: str
    filling: str
    t_start: float  # s, the filling cylinder leaves its back stop
    t_end: float  # s, it reaches the pack
    before: float  # Pa, pressure just before
    minimum: float  # Pa
    t_min: float  # s

    @property
    def depth(self) -> float:
        return self.before - self.minimum

    def to_json(self) -> Json:
        return {
            "cylinder": self.cylinder,
            "filling": self.filling,
            "window": [self.t_start, self.t_end],
            "depth": self.depth,
            "t_min": self.t_min,
            "before": self.before,
            "minimum": self.minimum,
        }


def fill_window(
    trace: Trace, cylinder: str, stroke: float, after: float = 0.0
) -> tuple[float, float]:
    """The first stroke of a cylinder after `after`: from leaving the stop to the pack."""
    t, x = trace["t"], trace[f"x/{cylinder}"]
    moving = (x > 0.02 * stroke) & (t > after)
    if not moving.any():
        return float("nan"), float("nan")
    i0 = int(np.argmax(moving))
    packed = (x >= stroke) & (t > t[i0])
    i1 = int(np.argmax(packed)) if packed.any() else len(t) - 1
    return float(t[i0]), float(t[i1])


def dip_during_fill(
    trace: Trace, cylinder: str, filling: str, stroke: float, after: float = 0.0
) -> Dip:
    t0, t1 = fill_window(trace, filling, stroke, after)
    t, p = trace["t"], trace[f"p/{cylinder}"]
    if np.isnan(t0):
        return Dip(cylinder, filling, t0, t1, float("nan"), float("nan"), float("nan"))
    i_before = max(int(np.searchsorted(t, t0)) - 5, 0)
    sel = (t >= t0) & (t <= t1)
    k = int(np.argmin(np.where(sel, p, np.inf)))
    return Dip(cylinder, filling, t0, t1, float(p[i_before]), float(p[k]), float(t[k]))


def tolerance_for(signal: str, p_tol: float) -> float:
    if signal.startswith("p/"):
        return p_tol
    return next((v for k, v in DEFAULT_TOLERANCES.items() if signal.startswith(k)), 0.0)


def compared_signals(a: Trace, b: Trace) -> list[str]:
    prefixes = ("p/", "x/", "w/", "v/", "a/", "T/out")
    return sorted(k for k in a if k in b and k != "t" and k.startswith(prefixes))


class ModelComparison(TypedDict):
    """What ``compare_models`` measured: both traces, their deviations and the dips."""

    scenario: Scenario
    models: tuple[str, str]  # the reference first
    traces: dict[str, Trace]
    deviations: dict[str, SignalDeviation]
    dips: dict[str, Dip]
    wall: dict[str, float]  # s, each model's run
    time_tol: float


def compare_models(
    sc: Scenario,
    models: tuple[str, str] = ("acausal", "causal"),
    p_tol: float = DEFAULT_TOLERANCES["p/"],
    time_tol: float = 0.01,
    dip_cylinder: str | None = None,
    dip_filling: str | None = None,
) -> ModelComparison:
    """Run both models and measure their deviations (the first model is the reference);
    the dip of ``dip_cylinder``'s pressure while ``dip_filling`` fills (default: the
    ``[compare]`` choice of ``reference/scoring.toml``, the paper's Figs. 13/14)."""
    dip = settings()["compare"]
    dip_cylinder, dip_filling = dip_cylinder or dip["dip_cylinder"], dip_filling or dip["filling"]
    traces: dict[str, Trace] = {}
    wall: dict[str, float] = {}
    circuit = load_circuit(sc.network)
    # the paper's load effect, where this gearbox has both cylinders (another may not)
    has_dip = {dip_cylinder, dip_filling} <= {c.name for c in circuit.cylinders}
    for m in models:
        # as `gbtest run --model` runs it: closed loop with its controller, faults, start
        t0 = time.perf_counter()
        traces[m] = run_scenario(sc, model=m).trace
        wall[m] = time.perf_counter() - t0
    ref, other = traces[models[0]], traces[models[1]]
    signals = compared_signals(ref, other)
    tols = {s: tolerance_for(s, p_tol) for s in signals}
    devs: dict[str, SignalDeviation] = compare_traces(
        ref, other, signals, value_tol=tols, time_tol=time_tol, dt=min(1e-3, time_tol),
        labels=models,
    )  # fmt: skip
    dips = {}
    if has_dip:
        stroke = circuit.cylinder(dip_filling).stroke
        for m in models:
            dips[m] = dip_during_fill(traces[m], dip_cylinder, dip_filling, stroke, 0.5)
    return {"scenario": sc, "models": models, "traces": traces, "deviations": devs, "dips": dips,
            "wall": wall, "time_tol": time_tol}  # fmt: skip


def to_json(result: ModelComparison) -> Json:
    sc: Scenario = result["scenario"]
    return {
        "scenario": sc.name,
        "file": sc.file,
        "reference": result["models"][0],
        "other": result["models"][1],
        "time_tol": result["time_tol"],
        "signals": {k: d.to_json() for k, d in result["deviations"].items()},
        "dip": {m: d.to_json() for m, d in result["dips"].items()},
        "wall_s": result["wall"],
    }


def write(result: ModelComparison, out: Path) -> list[Path]:
    """Both traces (NPZ), compare.json, and the paper's Figs. 13/14 (p_A, p_E) as SVG where
    the dip was measured."""
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for m, tr in result["traces"].items():
        files.append(save_trace(out / f"{m}.npz", tr))
    (out / "compare.json").write_text(json.dumps(to_json(result), indent=2))
    files.append(out / "compare.json")
    if not result["dips"]:
        return files
    dip = result["dips"][result["models"][0]]
    shade = [] if np.isnan(dip.t_start) else [(dip.t_start, dip.t_end, f"{dip.filling} fills")]
    panels = []
    for cyl in (dip.cylinder, dip.filling):
        series = [
            (f"p_{cyl} {m}", tr["t"], tr[f"p/{cyl}"] / BAR) for m, tr in result["traces"].items()
        ]
        panels.append(
            {"series": series, "ylabel": f"p_{cyl} / bar", "xlabel": "t / s", "shade": shade}
        )
    svg = subplots(panels, f"{result['scenario'].name}: {' vs '.join(result['models'])}")  # type: ignore[arg-type]
    plot = out / f"p{dip.cylinder}_p{dip.filling}.svg"  # pA_pE.svg on the reference gearbox
    plot.write_text(svg)
    files.append(plot)
    return files
