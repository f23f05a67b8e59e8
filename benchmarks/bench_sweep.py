"""Sweep benchmark: `python benchmarks/bench_sweep.py` (the same as `gbtest bench sweep`): the
224-variant failure matrix in-process, with -j 2 and on a two-worker LocalCluster."""

import sys
from pathlib import Path

from gbtest.bench.sweep import bench_sweep

if __name__ == "__main__":
    root = Path(__file__).resolve().parent.parent
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 1  # rounds: each mode keeps its best
    res = bench_sweep(root / "sweeps" / "failure_matrix.toml", repeats=repeats)
    for k, v in res.items():
        print(f"{k:40s} {v:.4g}" if isinstance(v, float) else f"{k:40s} {v}")
