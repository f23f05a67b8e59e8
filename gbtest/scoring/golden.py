"""Golden reference traces: each scenario run on the acausal reference, stored with its
provenance (model version, parameter hash, solver tolerances), and a run scored against them
(pressure and speed deviations with a tolerance tube, ``gbtest.scoring.deviation``)."""

from __future__ import annotations

import datetime
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from gbtest import __version__
from gbtest.paths import safe_name
from gbtest.plant.models import option_defaults
from gbtest.scenario.ids import parameter_hash
from gbtest.scenario.model import Scenario
from gbtest.scoring.deviation import compare_traces
from gbtest.scoring.signals import reference_sets
from gbtest.trace import load_trace, save_trace

# What a golden trace keeps (``SignalSets.kept`` of its gearbox): enough to score pressures,
# speeds and the gear, not every state; what it is scored by: ``SignalSets.scored``.
# Stored as integer steps of these quanta, delta-coded (a steady signal costs nothing): far
# finer than any tube, and a whole library of golden traces fits in about a megabyte.
QUANTA = {"t": 1e-6, "p/": 100.0, "w/": 1e-3, "a/": 1e-4, "gear/": 1.0}  # s, Pa, rad/s, m/s²
BAR = 1e5


def provenance(sc: Scenario, stats: dict[str, Any]) -> dict[str, Any]:
    return {
        "scenario": sc.name,
        "scenario_file": sc.file,
        "scenario_sha256": hashlib.sha256(Path(sc.file).read_bytes()).hexdigest(),
        "model": "acausal",
        "gbtest": __version__,
        "parameters_sha256": parameter_hash(),
        "solver": _solver(sc),
        "seed": sc.seed,
        "built": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "solver_stats": {k: v for k, v in stats.items() if isinstance(v, int | float)},
    }


def _solver(sc: Scenario) -> dict[str, Any]:
    """The acausal solver settings the run used: the plant's defaults, and the scenario's
    [plant] options where it runs open loop (the closed loop takes the defaults)."""
    used: dict[str, Any] = option_defaults("acausal")
    if sc.controller == "none":
        used |= {k: v for k, v in sc.plant.items() if k in used}
    return used


def _quantum(name: str) -> float:
    return next(q for prefix, q in QUANTA.items() if name.startswith(prefix))


def encode(
    trace: dict[str, np.ndarray], kept: tuple[str, ...] | None = None
) -> dict[str, np.ndarray]:
    """Each kept signal (default: the reference gearbox's) as delta-coded integer steps of
    its quantum, NaN samples as a mask."""
    out: dict[str, np.ndarray] = {}
    for name in ("t", *(kept or reference_sets().kept)):
        if name not in trace:
            continue
        v = np.asarray(trace[name], dtype=float)
        nan = np.isnan(v)
        steps = np.round(np.where(nan, 0.0, v) / _quantum(name)).astype(np.int64)
        out[name] = np.diff(steps, prepend=0)
        if nan.any():
            out[f"{name}#nan"] = np.packbits(nan)
    return out


def decode(stored: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name, d in stored.items():
        if name.endswith("#nan"):
            continue
        v = np.cumsum(d).astype(float) * _quantum(name)
        if f"{name}#nan" in stored:
            v[np.unpackbits(stored[f"{name}#nan"])[: len(v)].astype(bool)] = np.nan
        out[name] = v
    return out


def store(
    folder: Path,
    name: str,
    trace: dict[str, np.ndarray],
    prov: dict[str, Any],
    kept: tuple[str, ...] | None = None,
) -> Path:

    folder.mkdir(parents=True, exist_ok=True)
    prov = {**prov, "encoding": {"delta-coded integer steps": QUANTA}}
    path = save_trace(folder / f"{safe_name(name)}.npz", encode(trace, kept), level=9)
    (folder / f"{safe_name(name)}.json").write_text(json.dumps(prov, indent=2) + "\n")
    return path


def load(folder: Path, name: str) -> tuple[dict[str, np.ndarray], dict[str, Any]] | None:

    npz, meta = folder / f"{safe_name(name)}.npz", folder / f"{safe_name(name)}.json"
    if not npz.is_file():
        return None
    prov = json.loads(meta.read_text()) if meta.is_file() else {}
    return decode(load_trace(npz)), prov


def score(
    trace: dict[str, np.ndarray],
    ref: dict[str, np.ndarray],
    prov: dict[str, Any],
    p_tol_bar: float = 0.3,
    time_tol_s: float = 0.01,
    scored: tuple[str, ...] | None = None,
) -> dict[str, Any]:
    """Deviations of a run from its golden trace (of the ``scored`` signals, default the
    reference gearbox's); pressures in bar, speeds in rad/s."""
    signals = [s for s in scored or reference_sets().scored if s in trace and s in ref]
    tols = {s: p_tol_bar * BAR if s.startswith("p/") else 0.02 * float(np.ptp(ref[s]) or 1.0)
            for s in signals}  # fmt: skip
    n = min(len(trace["t"]), len(ref["t"]))
    a = {k: v[:n] for k, v in ref.items()}
    b = {k: v[:n] for k, v in trace.items() if k == "t" or k in signals}
    devs = compare_traces(a, b, signals, tols, time_tol=time_tol_s, labels=("golden", "run"))
    out: dict[str, Any] = {
        "parameters_match": prov.get("parameters_sha256") == parameter_hash(),
        "reference_built": prov.get("built"),
        "p_tol_bar": p_tol_bar,
        "time_tol_s": time_tol_s,
        "signals": {},
    }
    for name, d in devs.items():
        scale = BAR if name.startswith("p/") else 1.0
        out["signals"][name] = {
            "unit": "bar" if name.startswith("p/") else "SI",
            "rms": d.rms / scale,
            "max": d.max / scale,
            "t_max": d.t_max,
            "tube_ok": d.tube_ok,
            "violations": [list(v) for v in d.violations[:20]],
        }
    return out
