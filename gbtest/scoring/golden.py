"""Golden traces: each scenario run on a plant model, stored with its provenance (model,
gbtest version, parameter hash, solver tolerances) in a folder per model
(``reference/golden/acausal``: the reference; ``.../causal``: the causal model's own, for
its regression), and a run scored against them (pressure and speed deviations with a
tolerance tube, ``gbtest.scoring.deviation``)."""

from __future__ import annotations

import datetime
import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import TypedDict

import numpy as np

from gbtest import __version__
from gbtest.paths import safe_name
from gbtest.plant.models import option_defaults
from gbtest.scenario.ids import parameter_hash
from gbtest.scenario.model import Scenario
from gbtest.schema import Json
from gbtest.scoring.deviation import compare_traces
from gbtest.scoring.signals import reference_sets
from gbtest.trace import load_trace, save_trace
from gbtest.units import signal_unit

# What a golden trace keeps (``SignalSets.kept`` of its gearbox): enough to score pressures,
# speeds and the gear, not every state; what it is scored by: ``SignalSets.scored``.
# Stored as integer steps of these quanta, delta-coded (a steady signal costs nothing): far
# finer than any tube, and a whole library of golden traces fits in about a megabyte.
QUANTA = {"t": 1e-6, "p/": 100.0, "w/": 1e-3, "a/": 1e-4, "gear/": 1.0}  # s, Pa, rad/s, m/s²
BAR = 1e5


REFERENCE_MODEL = "acausal"  # the golden a run of another model falls back to


def provenance(sc: Scenario, stats: Mapping[str, float | str], model: str) -> Json:
    return {
        "scenario": sc.name,
        "scenario_file": sc.file,
        "scenario_sha256": hashlib.sha256(Path(sc.file).read_bytes()).hexdigest(),
        "model": model,
        "gbtest": __version__,
        "parameters_sha256": parameter_hash(),
        "solver": _solver(sc) if model == REFERENCE_MODEL else {},
        "seed": sc.seed,
        "built": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "solver_stats": {k: v for k, v in stats.items() if isinstance(v, int | float)},
    }


def _solver(sc: Scenario) -> dict[str, float | str]:
    """The acausal solver settings the run used: the plant's defaults, and the scenario's
    [plant] options where it runs open loop (the closed loop takes the defaults)."""
    used = option_defaults("acausal")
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
    prov: Json,
    kept: tuple[str, ...] | None = None,
) -> Path:

    folder.mkdir(parents=True, exist_ok=True)
    prov = {**prov, "encoding": {"delta-coded integer steps": QUANTA}}
    path = save_trace(folder / f"{safe_name(name)}.npz", encode(trace, kept), level=9)
    (folder / f"{safe_name(name)}.json").write_text(json.dumps(prov, indent=2) + "\n")
    return path


def load(
    folder: Path, name: str, model: str = REFERENCE_MODEL
) -> tuple[dict[str, np.ndarray], Json] | None:
    """The golden trace of a run of ``model``: its own model's (``folder/model``), else the
    reference's (``folder/acausal``), else one stored in ``folder`` itself; with its
    provenance, whose ``model`` says which it is."""
    for where in (folder / model, folder / REFERENCE_MODEL, folder):
        found = _load(where, name)
        if found is not None:
            return found
    return None


def _load(folder: Path, name: str) -> tuple[dict[str, np.ndarray], Json] | None:

    npz, meta = folder / f"{safe_name(name)}.npz", folder / f"{safe_name(name)}.json"
    if not npz.is_file():
        return None
    prov = json.loads(meta.read_text()) if meta.is_file() else {}
    return decode(load_trace(npz)), prov


class GoldenScore(TypedDict):
    """A run's deviations from its golden trace, as summary.json keeps them."""

    golden_model: str  # the model the golden trace was run on
    parameters_match: bool  # the golden trace was built with these parameters
    reference_built: object  # when (JSON: a string, or None where not recorded)
    p_tol_bar: float
    time_tol_s: float
    signals: dict[str, Json]  # by signal: unit, rms, max, t_max, tube_ok, violations


def score(
    trace: dict[str, np.ndarray],
    ref: dict[str, np.ndarray],
    prov: Mapping[str, object],
    p_tol_bar: float = 0.3,
    time_tol_s: float = 0.01,
    scored: tuple[str, ...] | None = None,
) -> GoldenScore:
    """Deviations of a run from its golden trace (of the ``scored`` signals, default the
    reference gearbox's); pressures in bar, speeds in rad/s."""
    signals = [s for s in scored or reference_sets().scored if s in trace and s in ref]
    tols = {s: p_tol_bar * BAR if s.startswith("p/") else 0.02 * float(np.ptp(ref[s]) or 1.0)
            for s in signals}  # fmt: skip
    n = min(len(trace["t"]), len(ref["t"]))
    a = {k: v[:n] for k, v in ref.items()}
    b = {k: v[:n] for k, v in trace.items() if k == "t" or k in signals}
    devs = compare_traces(a, b, signals, tols, time_tol=time_tol_s, labels=("golden", "run"))
    by_signal: dict[str, Json] = {}
    out: GoldenScore = {
        "golden_model": str(prov.get("model", REFERENCE_MODEL)),
        "parameters_match": prov.get("parameters_sha256") == parameter_hash(),
        "reference_built": prov.get("built"),
        "p_tol_bar": p_tol_bar,
        "time_tol_s": time_tol_s,
        "signals": by_signal,
    }
    for name, d in devs.items():
        scale = BAR if name.startswith("p/") else 1.0
        by_signal[name] = {
            "unit": "bar" if name.startswith("p/") else signal_unit(name),
            "rms": d.rms / scale,
            "max": d.max / scale,
            "t_max": d.t_max,
            "tube_ok": d.tube_ok,
            "violations": [list(v) for v in d.violations[:20]],
        }
    return out


def tube_failures(got: GoldenScore) -> list[str]:
    """One failure per signal that leaves the golden trace's tube: where and by how much."""
    out = []
    for name, d in got["signals"].items():
        if d["tube_ok"]:
            continue
        out.append(
            f"{name} leaves the golden trace's tube ({got['golden_model']} model): "
            f"{d['max']:.3g} {d['unit']} off at {d['t_max']:.3f} s"
        )
    return out
