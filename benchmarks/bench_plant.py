"""Plant benchmark: `python benchmarks/bench_plant.py` (the same as `gbtest bench plant`).

Prints the real-time factor of the causal plant (paper scenario, 1 kHz), the cost of each part
of its step (µs per step), and the acausal reference's (BDF, LSODA and Radau on its compiled
evaluation, BDF on the Python one; 5 s simulated) with its solver statistics.
"""

from pathlib import Path

from gbtest.bench.runs import bench_plant

if __name__ == "__main__":
    res = bench_plant(Path(__file__).resolve().parent.parent / "scenarios" / "paper_n12.toml")
    for k, v in res.items():
        print(f"{k:28s} {v:.4g}" if isinstance(v, float) else f"{k:28s} {v}")
