"""``gbtest identify``: a scenario's plant fitted to a recording, checked on a second one."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gbtest.errors import InputError
from gbtest.hydraulics.circuit import load_circuit
from gbtest.identify.fit import Fit, Problem, default_signals, identify, rms_of, unknowns
from gbtest.identify.recording import load_recording
from gbtest.identify.report import Validation, as_json, write
from gbtest.scenario.load import load_scenario
from gbtest.schema import Json
from gbtest.session.executors import Batches

DEFAULT_OUT = Path("reports") / "identify"


@dataclass
class Identified:
    fit: Fit
    summary: Json
    files: list[Path]
    out: Path


@dataclass
class IdentifyRequest:
    recording: Path
    scenario: Path
    fit: list[str]
    signals: list[str] | None = None  # None: those of reference/identify.toml it has
    starts: int = 1
    jobs: int = 1
    cluster: str | None = None  # a Dask scheduler's tcp://HOST:PORT, or local
    workers: int = 2  # a local cluster's worker processes
    seed: int = 0
    model: str = "causal"
    validate: Path | None = None
    out: Path | None = None
    check: str | None = "acausal"  # the model the fit is checked on (None: none)


def run_identification(
    req: IdentifyRequest, progress: Callable[[str], None] | None = None
) -> Identified:
    """Fit, validate where asked, and write identify.json, parameters.toml and
    identify.html into the output folder."""
    if not req.fit:
        raise InputError("", "--fit", "expected one or more parameter paths, comma-separated")
    for option, value in (("--model", req.model), ("--check-model", req.check or "acausal")):
        if value not in ("causal", "acausal"):
            raise InputError("", option, f"expected causal or acausal, got {value!r}")
    sc = load_scenario(req.scenario)
    circuit = load_circuit(sc.network, sc.parameters)
    rec = load_recording(req.recording, circuit)
    us = unknowns(sc, req.fit)
    signals = req.signals or [s for s in default_signals() if rec.has(s)]
    if not signals:
        raise InputError(
            rec.file, "", f"has none of the signals to fit: {', '.join(default_signals())}"
        )
    problem = Problem(sc, rec, us, signals, req.model)
    t0 = time.perf_counter()
    batch = Batches(problem, req.jobs, req.cluster, req.workers)
    try:
        fit = identify(problem, req.starts, batch, req.seed, progress)
    finally:
        batch.close()
    wall = time.perf_counter() - t0
    validation = None
    if req.validate is not None:
        other = Problem(sc, load_recording(req.validate, circuit), us, signals, req.model)
        r_nom = other.residuals(np.ones(len(us)))
        r_fit = other.residuals(fit.estimate / problem.theta0)
        validation = Validation(other.recording.file, rms_of(other, r_nom, r_fit))
    summary = as_json(fit, problem, wall, validation)
    if req.check is not None and req.check != req.model:
        # the fitted values on the other formulation: a fit that holds only on the model it
        # was made with describes that model, not the gearbox
        other = Problem(sc, rec, us, signals, req.check)
        r_nom, r_fit = (
            other.residuals(np.ones(len(us))),
            other.residuals(fit.estimate / problem.theta0),
        )
        rms = {s: {"nominal": a, "fitted": b} for s, (a, b) in rms_of(other, r_nom, r_fit).items()}
        summary["reference_check"] = {"model": req.check, "rms": rms}
    out = req.out or DEFAULT_OUT / req.recording.stem
    nominal = problem.simulate(problem.theta0)
    fitted = problem.simulate(fit.estimate)
    return Identified(fit, summary, write(out, fit, problem, summary, nominal, fitted), out)
