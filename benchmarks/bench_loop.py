"""Closed-loop benchmark: `python benchmarks/bench_loop.py` (the same as `gbtest bench loop`)."""

from pathlib import Path

from gbtest.bench.runs import bench_loop

if __name__ == "__main__":
    root = Path(__file__).resolve().parent.parent
    res = bench_loop(root / "scenarios" / "paper_n12_closed_loop.toml")
    for k, v in res.items():
        print(f"{k:28s} {v:.4g}" if isinstance(v, float) else f"{k:28s} {v}")
