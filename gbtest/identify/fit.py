"""Plant parameters fitted to a recording: the plant, driven by the recording's own inputs,
reproduces its outputs (docs/identification.md).

The unknowns are scaled by their nominal values (x = θ/θ₀), so that one relative difference
step and one trust region suit a stroke in metres and a bulk modulus in pascals alike. Each
residual is (simulated − recorded)/σ of its signal (``reference/identify.toml``). The fit is
scipy's ``least_squares`` (trust-region reflective, within bounds), its Jacobian forward
differences of whole plant runs, which run side by side in a ``Batch`` (worker processes, a
Dask cluster: ``gbtest.session.executors.Batches``); several starts
where the problem may not be convex, the best kept.

At the optimum, the covariance of the estimates is s²·(JᵀJ)⁻¹ with s² the residual variance
(the sum of squares over m − n): the linearised confidence region. It is honest for white
measurement noise; residuals correlated in time (a model error) make it too narrow.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np
import scipy

from gbtest.errors import InputError
from gbtest.hydraulics.circuit import circuit_fields, circuit_tables, load_circuit
from gbtest.identify.recording import Recording, replayed_inputs
from gbtest.identify.settings import settings
from gbtest.mechanics.loader import network_fields, network_tables
from gbtest.parameters import Parameters, apply, parse, written
from gbtest.plant.base import plant_inputs
from gbtest.plant.models import make_plant
from gbtest.run.start import rolling
from gbtest.scenario.model import Scenario
from gbtest.schema import Number, read_toml

Z95 = 1.959964  # two-sided 95 % of the normal distribution
STEP_S = 1e-3  # the plant's instants the recording's inputs are replayed on (its trace step)


def sigma_of(signal: str) -> float:
    table = settings()["signals"]
    assert isinstance(table, dict)
    entry = table.get(signal)
    if isinstance(entry, dict) and isinstance(entry.get("sigma"), int | float):
        return float(entry["sigma"])
    raise InputError("reference/identify.toml", f'signals."{signal}"', "no sigma for this signal")


def default_signals() -> list[str]:
    table = settings()["signals"]
    assert isinstance(table, dict)
    return [k for k in table if not k.startswith("p/")]


def _fit_setting(key: str) -> float:
    fit = settings()["fit"]
    assert isinstance(fit, dict)
    return float(fit[key])


@dataclass(frozen=True)
class Unknown:
    """One parameter to fit: its path, its value in the files, and its bounds (SI)."""

    path: str
    nominal: float
    lower: float
    upper: float


def unknowns(sc: Scenario, paths: Sequence[str], source: str = "--fit") -> list[Unknown]:
    """The parameters at ``paths`` of the scenario's circuit and network: each must be a
    numeric field the files have; its bounds are its field's range within nominal/span ..
    nominal·span."""
    if sc.model not in ("causal", "acausal"):
        raise InputError(sc.file, "scenario.model", "identification needs a plant model")
    probe = parse({p: 0.0 for p in paths}, source)
    circuit = load_circuit(sc.network)
    files = {
        "circuit": (circuit_tables(read_toml(sc.network, None)), circuit_fields, "the circuit"),
        "network": (network_tables(circuit.mechanics), network_fields, "the network"),
    }
    out = []
    span = _fit_setting("span")
    for o in probe.items:
        items, fields_of, what = files[o.file]
        value = written(o, items, fields_of)
        if value is None:
            apply([replace(o, value=1.0)], items, fields_of, what)  # says what the path misses
            raise o.fail("expected a field with a value to start from")
        if not isinstance(value, int | float) or isinstance(value, bool) or value == 0.0:
            raise o.fail(f"expected a numeric field other than 0 to fit, got {value!r}")
        fields = fields_of(o.kind)
        assert fields is not None  # written() found it
        lo, hi = sorted((value / span, value * span))
        spec = fields[o.field].spec
        if isinstance(spec, Number):
            lo = max(lo, spec.min if spec.min is not None else -math.inf)
            lo = max(lo, spec.above * (1 + 1e-9) if spec.above is not None else -math.inf)
            hi = min(hi, spec.max if spec.max is not None else math.inf)
        elif value > 0:
            lo = max(lo, 0.0)
        out.append(Unknown(o.path, float(value), float(lo), float(hi)))
    return out


@dataclass
class Problem:
    """A scenario's plant, driven by a recording's inputs, against the recording's outputs."""

    scenario: Scenario
    recording: Recording
    unknowns: list[Unknown]
    signals: list[str]
    model: str = "causal"
    fixed: Parameters = field(init=False)  # what the scenario itself sets: its [parameters]

    def __post_init__(self) -> None:
        missing = [s for s in self.signals if not self.recording.has(s)]
        if missing:
            has = ", ".join(sorted(k for k in self.recording.signals if "/" in k)[:12])
            raise InputError(
                self.recording.file,
                missing[0],
                f"the recording has no such signal to fit against; it has {has}, ...",
            )
        self.sigmas = np.array([sigma_of(s) for s in self.signals])
        self.fixed = self.scenario.parameters
        t = self.recording.t
        self.duration = float(round(t[-1] / STEP_S) * STEP_S)
        self.theta0 = np.array([u.nominal for u in self.unknowns])
        names = plant_inputs(load_circuit(self.scenario.network))
        self.inputs = replayed_inputs(self.recording, names, STEP_S, self.model != "acausal")
        # Each sample's uncertainty: the signal's own, and the plant's time resolution (an
        # element engages on the step's grid: an instant is known to ±h/2, uniform) times
        # how fast the signal moves there (the effective-variance method)
        # A sample the recording does not have (NaN: between two frames of a CAN log)
        # weighs nothing.
        self.weights, self.valid = [], []
        for s, sigma in zip(self.signals, self.sigmas, strict=True):
            v = self.recording.signals[s]
            ok = np.isfinite(v)
            if np.count_nonzero(ok) < 2:
                raise InputError(self.recording.file, s, "fewer than two samples of it")
            rate = np.gradient(np.interp(t, t[ok], v[ok]), t)
            w = 1.0 / np.sqrt(sigma**2 + (STEP_S * rate) ** 2 / 12.0)
            self.weights.append(np.where(ok, w, 0.0))
            self.valid.append(ok)

    def parameters(self, theta: Sequence[float] | np.ndarray) -> Parameters:
        table = {u.path: float(v) for u, v in zip(self.unknowns, theta, strict=True)}
        return self.fixed + parse(table, "identify")

    def simulate(self, theta: Sequence[float] | np.ndarray) -> dict[str, np.ndarray]:
        sc = self.scenario
        plant = make_plant(
            self.model, sc.network, self.inputs, sc.file, parameters=self.parameters(theta),
            options=dict(sc.plant) if self.model == sc.model else None,
            oil_temp_c=sc.oil_temp_c,
        )  # fmt: skip
        if sc.initial is not None:
            rolling(plant, sc.initial, (), sc.file, lambda: None, "the recording at t = 0")
        return plant.run(self.duration)

    def residuals_of(self, trace: Mapping[str, np.ndarray]) -> np.ndarray:
        t = self.recording.t
        parts = []
        for s, w, ok in zip(self.signals, self.weights, self.valid, strict=True):
            sim = np.interp(t, trace["t"], trace[s])
            parts.append(
                np.where(ok, (sim - np.where(ok, self.recording.signals[s], 0.0)) * w, 0.0)
            )
        return np.concatenate(parts)

    def residuals(self, x: np.ndarray) -> np.ndarray:
        """The weighted residuals at x = θ/θ₀."""
        return self.residuals_of(self.simulate(x * self.theta0))


# -- evaluation, side by side ---------------------------------------------------------------------
class Batch(Protocol):
    """Where a batch of points is evaluated, each ``fn(problem, x)`` with the problem the
    batch was made with (``gbtest.session.executors.Batches``: worker processes or a Dask
    cluster's workers, each holding the problem)."""

    def map(
        self, fn: Callable[[Problem, np.ndarray], np.ndarray], xs: Sequence[np.ndarray]
    ) -> list[np.ndarray]: ...


def _residuals(problem: Problem, x: np.ndarray) -> np.ndarray:
    return problem.residuals(x)


class Evaluator:
    """The residuals at many points: in this process, or side by side in a batch."""

    def __init__(self, problem: Problem, batch: Batch | None = None) -> None:
        self.problem, self.batch = problem, batch
        self.count = 0

    def many(self, xs: list[np.ndarray]) -> list[np.ndarray]:
        self.count += len(xs)
        if self.batch is None or len(xs) == 1:  # one point: here, without the round trip
            return [self.problem.residuals(x) for x in xs]
        return self.batch.map(_residuals, xs)


@dataclass
class Fit:
    """The estimates and what the recording says about them."""

    unknowns: list[Unknown]
    estimate: np.ndarray  # SI
    stderr: np.ndarray  # SI, the linearised standard errors
    correlation: np.ndarray
    cost: float  # ½ Σ r² at the optimum
    residual_sigma: float  # s: the residuals' spread, in units of the signals' sigma
    evaluations: int
    starts: list[tuple[np.ndarray, float]]  # each start's (x0, final cost)
    rms: dict[str, tuple[float, float]]  # per signal: RMS error at nominal and at the fit (SI)
    notes: list[str]  # what the recording cannot tell

    @property
    def interval(self) -> np.ndarray:
        """The 95 % confidence half-width of each estimate (SI)."""
        return Z95 * self.stderr


def identify(
    problem: Problem,
    starts: int = 1,
    batch: Batch | None = None,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> Fit:
    """Fit the problem's unknowns; ``starts`` > 1 adds starts drawn within ±30 % of the
    nominal values (log-uniform, within the bounds)."""
    n = len(problem.unknowns)
    th0 = problem.theta0
    lower = np.array([u.lower for u in problem.unknowns]) / th0
    upper = np.array([u.upper for u in problem.unknowns]) / th0
    lo, hi = np.minimum(lower, upper), np.maximum(lower, upper)
    step = _fit_setting("diff_step")
    ev = Evaluator(problem, batch)
    cache: dict[bytes, np.ndarray] = {}

    def fun(x: np.ndarray) -> np.ndarray:
        key = x.tobytes()
        if key not in cache:
            cache[key] = ev.many([x])[0]
        return cache[key]

    def jac(x: np.ndarray) -> np.ndarray:
        r0 = fun(x)
        hs = step * np.maximum(np.abs(x), 1.0)
        # step away from a bound that is too near
        sign = np.where(x + hs > hi, -1.0, 1.0)
        pts = [x + sign[i] * hs[i] * np.eye(n)[i] for i in range(n)]
        cols = ev.many(pts)
        return np.column_stack([(c - r0) / (sign[i] * hs[i]) for i, c in enumerate(cols)])

    rng = np.random.default_rng(seed)
    x_starts = [np.ones(n)]
    for _ in range(starts - 1):
        x_starts.append(np.clip(np.exp(rng.uniform(np.log(0.7), np.log(1.3), n)), lo, hi))
    best = None
    tried: list[tuple[np.ndarray, float]] = []
    r_nominal = fun(np.ones(n))
    for k, xs in enumerate(x_starts):
        res = scipy.optimize.least_squares(
            fun,
            np.clip(xs, lo, hi),
            jac=jac,
            bounds=(lo, hi),
            x_scale=1.0,
            xtol=1e-6,
            ftol=1e-8,
            max_nfev=60,
        )
        tried.append((xs, float(res.cost)))
        if progress is not None:
            progress(f"start {k + 1} of {len(x_starts)}: cost {res.cost:.4g}")
        if best is None or res.cost < best.cost:
            best = res
    assert best is not None
    J = jac(best.x)
    r = fun(best.x)
    evaluations = ev.count
    m = len(r)
    s2 = float(r @ r) / max(m - n, 1)
    inv = np.linalg.pinv(J.T @ J)
    cov_x = s2 * inv + _grid_covariance(problem, best.x, inv @ J.T)
    std_x = np.sqrt(np.clip(np.diag(cov_x), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_x / np.outer(std_x, std_x)
    corr = np.nan_to_num(corr)
    estimate = best.x * th0
    stderr = std_x * np.abs(th0)
    rms = rms_of(problem, r_nominal, r)
    notes = _notes(problem.unknowns, estimate, stderr, corr)
    return Fit(problem.unknowns, estimate, stderr, corr, float(best.cost), math.sqrt(s2),
               evaluations, tried, rms, notes)  # fmt: skip


def _grid_covariance(problem: Problem, x: np.ndarray, A: np.ndarray) -> np.ndarray:
    """What the time grids leave open: the plant makes an element stick or break away on
    one of its steps, and the recording samples the real instant on its own grid, so the two
    instants differ by the difference of two uniform errors of ±h/2 (variance h²/6), and the
    run after it, up to the next such instant, is as if shifted by that much. A shift δt of a
    stretch e moves the residuals by g_e·δt (g_e: the weighted rate of the simulated signals
    there), and the estimates by A·g_e·δt (A: the least-squares solution operator); the
    stretches are independent."""
    trace = problem.simulate(x * problem.theta0)
    t = problem.recording.t
    modes = [np.interp(t, trace["t"], v) for k, v in trace.items() if k.startswith("mode/")]
    changes = {0, len(t)}
    for m in modes:
        changes |= set((np.flatnonzero(np.diff(m) != 0.0) + 1).tolist())
    bounds = sorted(changes)
    rates = [
        np.gradient(np.interp(t, trace["t"], trace[s]), t) * w
        for s, w in zip(problem.signals, problem.weights, strict=True)
    ]
    cov = np.zeros((A.shape[0], A.shape[0]))
    index = np.arange(len(t))
    for a, b in itertools.pairwise(bounds):
        inside = (index >= a) & (index < b)
        g = np.concatenate([np.where(inside, r, 0.0) for r in rates])
        d = A @ g
        cov += np.outer(d, d) * STEP_S**2 / 6.0
    return cov


def rms_of(
    problem: Problem, r_nominal: np.ndarray, r_fit: np.ndarray
) -> dict[str, tuple[float, float]]:
    """RMS of (simulated − recorded) per signal, SI: at the nominal values and at the fit."""
    m = len(problem.recording.t)
    out = {}
    for i, (s, w, ok) in enumerate(
        zip(problem.signals, problem.weights, problem.valid, strict=True)
    ):
        a, b = (r[i * m : (i + 1) * m][ok] / w[ok] for r in (r_nominal, r_fit))
        out[s] = (float(np.sqrt(np.mean(a * a))), float(np.sqrt(np.mean(b * b))))
    return out


def _notes(us: list[Unknown], est: np.ndarray, se: np.ndarray, corr: np.ndarray) -> list[str]:
    """What the recording cannot tell apart, in words."""
    loose = _fit_setting("undetermined")
    tight = _fit_setting("correlated")
    notes = []
    for u, e, s in zip(us, est, se, strict=True):
        if Z95 * s > loose * abs(e):
            notes.append(
                f"{u.path} is not determined by these signals: its 95 % interval "
                f"(±{Z95 * s:.3g}) is wider than {loose:.0%} of the estimate"
            )
    for i in range(len(us)):
        for j in range(i + 1, len(us)):
            if abs(corr[i, j]) > tight:
                notes.append(
                    f"{us[i].path} and {us[j].path} cannot be told apart (correlation "
                    f"{corr[i, j]:+.3f}): the recording fixes a combination of them, not each"
                )
    return notes
