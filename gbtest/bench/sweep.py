"""Sweep throughput (figures, never asserted in tests): one sweep run end to end by
``gbtest run`` in-process, with ``-j N`` worker processes and on a ``LocalCluster`` of N
workers; speed-ups against the in-process run, and the executors' overhead per variant.

Each run is a fresh ``gbtest run`` process, as a user starts it, so the wall times include
the start-up (imports, loading the sweep, starting the cluster) and the reports. The task
timings each worker records (when a variant started, how long it computed) give the
overhead that lies between the variants: on each worker, the gaps between one variant's end
and the next one's start, summed over the workers and divided by the number of variants.
That is the cost of handing a variant to a worker and its result back (scheduling,
pickling, transfer), without the start-up and without the idle tail of the last variants.
"""

from __future__ import annotations

import itertools
import json
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from gbtest.errors import GbtestError
from gbtest.schema import Entry, Json


def _burn(n: int) -> float:
    t0 = time.perf_counter()
    s = 0
    for i in range(n):
        s += i * i
    return time.perf_counter() - t0


def parallel_capacity(workers: int, n: int = 5_000_000) -> float:
    """How many CPUs' worth of work ``workers`` busy processes get right now: a pure-Python
    loop alone, then in ``workers`` processes at once (about 2.0 on an idle two-core
    machine, less when other work shares it). The speed-ups are only as good as this."""

    alone = min(_burn(n) for _ in range(2))
    with ProcessPoolExecutor(max_workers=workers) as pool:
        list(pool.map(_burn, [n // 10] * workers))  # the workers started
        together = max(pool.map(_burn, [n] * workers))
    return workers * alone / together


def _run(sweep: Path, out: Path, args: list[str]) -> float:
    cmd = [sys.executable, "-m", "gbtest.cli", "run", str(sweep), "--out", str(out), *args]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode not in (0, 1):  # 1: a variant failed its expectations, still a result
        last = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise GbtestError(f"bench sweep: {' '.join(args) or 'in-process'} run failed: {last}")
    return wall


def task_timings(entries: list[Entry]) -> dict[str, float]:
    """From the summary entries' ``run`` records: the variants' summed compute time, the span
    from the first start to the last end, and the gaps between variants on each worker."""
    runs = [e["run"] for e in entries if e.get("run")]
    by_worker: dict[str, list[tuple[float, float]]] = {}
    for r in runs:
        by_worker.setdefault(r["worker"], []).append((r["started"], r["started"] + r["compute_s"]))
    gaps = 0.0
    for spans in by_worker.values():
        spans.sort()
        gaps += sum(max(0.0, b[0] - a[1]) for a, b in itertools.pairwise(spans))
    starts = [r["started"] for r in runs]
    ends = [r["started"] + r["compute_s"] for r in runs]
    return {
        "n": float(len(runs)),
        "workers": float(len(by_worker)),
        "compute_s": sum(r["compute_s"] for r in runs),
        "span_s": max(ends) - min(starts) if runs else 0.0,
        "gaps_s": gaps,
    }


def _results(out: Path) -> list[tuple[object, ...]]:
    entries = json.loads((out / "summary.json").read_text())["scenarios"]
    return [
        (e["id"], e["verdict"], e.get("trace_sha256"), json.dumps(e.get("shifts"))) for e in entries
    ]


def bench_sweep(sweep: Path, workers: int = 2, repeats: int = 1) -> Json:
    """The sweep in-process, with -j workers and on a LocalCluster of that many workers;
    with repeats, the modes take turns and each keeps its fastest run (the machine may be
    shared: the slower runs are the ones something else got in the way of)."""
    modes = {
        "serial": [],
        "processes": ["-j", str(workers)],
        "local_cluster": ["--cluster", "local", "--workers", str(workers)],
    }
    res: Json = {"sweep": str(sweep), "workers": workers, "repeats": repeats}
    res["cpus_available_before"] = parallel_capacity(workers)
    best: dict[str, tuple[float, dict[str, float]]] = {}
    results: dict[str, list[tuple[object, ...]]] = {}
    with tempfile.TemporaryDirectory(prefix="gbtest-bench-") as tmp:
        for _ in range(repeats):
            for mode, args in modes.items():
                out = Path(tmp) / mode
                wall = _run(sweep, out, args)
                entries = json.loads((out / "summary.json").read_text())["scenarios"]
                if mode not in best or wall < best[mode][0]:
                    best[mode] = (wall, task_timings(entries))
                results[mode] = _results(out)
                shutil.rmtree(out)  # a sweep's traces take ~1 MB a variant
    res["cpus_available_after"] = parallel_capacity(workers)
    serial_wall, serial = best["serial"]
    n = int(serial["n"])
    mean = serial["compute_s"] / n
    res["variants"] = n
    for mode, (wall, t) in best.items():
        res[f"{mode}_wall_s"] = wall
        res[f"{mode}_variants_per_s"] = n / wall
        res[f"{mode}_sweep_span_s"] = t["span_s"]  # first variant's start to last's end
        res[f"{mode}_mean_variant_s"] = t["compute_s"] / n
        if mode == "serial":
            continue
        res[f"{mode}_speedup"] = serial_wall / wall
        res[f"{mode}_span_speedup"] = serial["span_s"] / t["span_s"]
        per = t["gaps_s"] / n
        res[f"{mode}_overhead_ms_per_variant"] = 1e3 * per
        res[f"{mode}_overhead_pct_of_variant"] = 100.0 * per / mean
        # everything that is not variant work, start-up and idle tail included
        res[f"{mode}_all_overhead_ms_per_variant"] = (
            1e3 * (wall * t["workers"] - t["compute_s"]) / n
        )
    res["identical_results"] = all(r == results["serial"] for r in results.values())
    return res
