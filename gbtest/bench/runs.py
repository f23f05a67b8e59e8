"""Benchmarks (figures, never asserted in tests): plant real-time factors and solver effort."""

from __future__ import annotations

import statistics
import time
from pathlib import Path

from gbtest.bench.loop_profile import profile_loop
from gbtest.errors import InputError
from gbtest.plant.acausal_jit import python_evaluation
from gbtest.plant.causal_profile import profile_parts
from gbtest.plant.models import make_plant
from gbtest.run.closed_loop import ClosedLoop, LoopOptions
from gbtest.run.realtime import pinned
from gbtest.scenario.load import load_scenario
from gbtest.schema import Json


def bench_plant(scenario: Path, repeats: int = 5, cpu: int | None = None) -> Json:
    """Causal plant alone at its step; the acausal reference with BDF, LSODA and Radau (its
    evaluation compiled), and with BDF on the Python evaluation; on one CPU (``pinned``)."""
    with pinned(cpu) as got:
        return {"cpu": got, **_bench_plant(scenario, repeats)}


def _bench_plant(scenario: Path, repeats: int) -> Json:
    sc = load_scenario(scenario)
    if sc.model == "drivetrain":
        raise InputError(sc.file, "scenario.model", "bench plant needs a plant scenario")
    T = sc.duration
    # The first causal run loads the compiled kernel from numba's cache (or compiles it).
    t0 = time.perf_counter()
    make_plant("causal", sc.network, sc.inputs).run(T)
    first_s = time.perf_counter() - t0
    walls, kernels = [], []
    for _ in range(repeats):
        p = make_plant("causal", sc.network, sc.inputs)
        t0 = time.perf_counter()
        p.run(T)
        walls.append(time.perf_counter() - t0)
        kernels.append(p.stats["kernel_s"])
    causal_rtf = T / statistics.median(walls)
    # µs per step of each part of the step (the kernel's loop built with a clock)
    parts = profile_parts(sc.network, sc.inputs, T, repeats)
    out: Json = {
        "scenario": sc.name,
        "simulated_s": T,
        "causal_step_s": p.h,
        "causal_rtf": causal_rtf,
        # the fastest run: on a shared machine the least disturbed, the one to compare
        "causal_rtf_best": T / min(walls),
        "causal_kernel_rtf": T / statistics.median(kernels),
        "causal_kernel_rtf_best": T / min(kernels),
        "causal_us_per_step": 1e6 * statistics.median(kernels) / p.stats["steps"],
        "causal_first_run_s": first_s,
        # what the clock left out as disturbed (switched out), a share of the ticks
        "causal_part_disturbed_share": parts.pop("disturbed_share"),
        **{f"causal_part_{name}_us": us for name, us in parts.items()},
    }
    # The compiled acausal evaluation's first use: numba compiles it, or loads it from its
    # cache (the runs below then compile nothing).
    t0 = time.perf_counter()
    make_plant("acausal", sc.network, sc.inputs).warm_up()
    out["acausal_first_run_s"] = time.perf_counter() - t0
    acausal_rtf = 0.0
    for method, key in (("BDF", "acausal"), ("LSODA", "acausal_lsoda"), ("Radau", "acausal_radau")):
        ap = make_plant("acausal", sc.network, sc.inputs, options={"method": method})
        ap.run(T)
        # the solver's time (the run's own clock), not the trace's assembly after it
        st = ap.stats
        out[f"{key}_rtf"] = T / st["wall_s"]
        if method == "BDF":
            acausal_rtf = T / st["wall_s"]
        out[f"{key}_steps"] = st["steps"]
        out[f"{key}_rhs_evals"] = st["nfev"]
        out[f"{key}_jac_evals"] = st["njev"]
        out[f"{key}_segments"] = st["segments"]
    with python_evaluation():  # the reference the compiled evaluation is held to
        ap = make_plant("acausal", sc.network, sc.inputs)
        ap.run(T)
    python_rtf = T / ap.stats["wall_s"]
    out["acausal_python_rtf"] = python_rtf
    out["acausal_compiled_over_python"] = acausal_rtf / python_rtf
    out["causal_over_acausal"] = causal_rtf / acausal_rtf
    return out


def bench_loop(
    scenario: Path, repeats: int = 3, profile: bool = False, cpu: int | None = None
) -> Json:
    """Closed loop in lock-step: causal plant, virtual EGS, CAN codec on the lock-step bus;
    with ``profile``, one more run whose parts are timed (``gbtest.bench.loop_profile``):
    µs per controller cycle of each, beside the unprofiled figures; on one CPU
    (``pinned``)."""
    with pinned(cpu) as got:
        return {"cpu": got, **_bench_loop(scenario, repeats, profile)}


def _bench_loop(scenario: Path, repeats: int, profile: bool) -> Json:
    sc = load_scenario(scenario)
    if sc.controller != "virtual":
        raise InputError(sc.file, "scenario.controller", "bench loop needs controller = 'virtual'")

    def make() -> ClosedLoop:
        return ClosedLoop(sc.network, sc.inputs, LoopOptions(sc.calibration))

    make().run(min(sc.duration, 1.0))
    walls = []
    for _ in range(repeats):
        loop = make()
        t0 = time.perf_counter()
        loop.run(sc.duration)
        walls.append(time.perf_counter() - t0)
    wall = statistics.median(walls)
    cycles = round(sc.duration / loop.cal.cycle_s)
    out: Json = {
        "scenario": sc.name,
        "simulated_s": sc.duration,
        "closed_loop_rtf": sc.duration / wall,
        "closed_loop_rtf_best": sc.duration / min(walls),
        "us_per_controller_cycle": 1e6 * wall / cycles,
        "frames_per_s": len(loop.recorder.messages) / wall,
    }
    if profile:
        parts = profile_loop(make, sc.duration)
        out |= {f"profile_{part}_us": us for part, us in parts.items()}
    return out
