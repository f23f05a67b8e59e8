"""``gbtest bench identify``: identification on a synthetic recording with a known truth
(``gbtest.identify.synthetic``): the plant runs it takes, its wall time in this process and
with worker processes, and each estimate's error against its interval. Figures, never
asserted in tests (tests/integration/test_identify.py asserts what the fit must find)."""

from __future__ import annotations

import time
from pathlib import Path

from gbtest.identify.fit import Problem, default_signals, identify, unknowns
from gbtest.identify.recording import from_trace
from gbtest.identify.synthetic import synthetic_recording, truth_factors
from gbtest.scenario.load import load_scenario
from gbtest.schema import Entry, Json
from gbtest.session.executors import Batches


def bench_identify(scenario: Path, jobs: int = 2, seed: int = 1) -> Json:
    sc = load_scenario(scenario)
    factors = truth_factors()  # reference/identify.toml
    us = unknowns(sc, list(factors))
    truth = {u.path: u.nominal * factors[u.path] for u in us}
    rec = from_trace(synthetic_recording(sc, truth, seed), "synthetic")
    problem = Problem(sc, rec, us, default_signals())
    runs: dict[str, float] = {}
    fit = None
    for j in sorted({1, jobs}):
        t0 = time.perf_counter()
        batch = Batches(problem, j)
        try:
            fit = identify(problem, batch=batch)
        finally:
            batch.close()
        runs[f"wall_s_j{j}"] = time.perf_counter() - t0
    assert fit is not None
    rows = []
    for u, e, ci in zip(fit.unknowns, fit.estimate, fit.interval, strict=True):
        rows.append({"path": u.path, "truth": truth[u.path], "estimate": float(e),
                     "error_pct": 100.0 * (float(e) / truth[u.path] - 1.0),
                     "interval_pct": 100.0 * float(ci) / abs(float(e)),
                     "within": abs(float(e) - truth[u.path]) <= float(ci)})  # fmt: skip
    return {"scenario": sc.name, "evaluations": fit.evaluations, **runs,
            "speedup": runs["wall_s_j1"] / runs[f"wall_s_j{jobs}"] if jobs > 1 else 1.0,
            "estimates": rows, "notes": fit.notes}  # fmt: skip


def print_identify(res: Entry) -> None:
    print(f"{res['scenario']}: {res['evaluations']} plant runs per fit; "
          + ", ".join(f"{k} {v:.1f}" for k, v in res.items() if k.startswith("wall_s"))
          + f"; speed-up {res['speedup']:.2f}")  # fmt: skip
    print(f"{'parameter':<30}{'truth':>12}{'estimate':>12}{'error %':>9}{'95 % ±%':>9}  within")
    for r in res["estimates"]:
        print(f"{r['path']:<30}{r['truth']:>12.4g}{r['estimate']:>12.4g}"
              f"{r['error_pct']:>9.2f}{r['interval_pct']:>9.2f}  {r['within']}")  # fmt: skip
    for n in res["notes"]:
        print(f"note: {n}")
