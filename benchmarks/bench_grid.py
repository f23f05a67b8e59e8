"""Grid benchmark: `python benchmarks/bench_grid.py [processes]` (the same as `gbtest bench
grid`): 1,000 and 10,000 variants of sweeps/fill_grid_A.toml on a two-worker LocalCluster (or
with -j 2), the client's variants per second and peak resident size."""

import sys
from pathlib import Path

from gbtest.bench.grid import bench_grid

if __name__ == "__main__":
    root = Path(__file__).resolve().parent.parent
    mode = sys.argv[1] if len(sys.argv) > 1 else "cluster"
    res = bench_grid(root / "sweeps" / "fill_grid_A.toml", [1000, 10000], mode)
    for k, v in res.items():
        print(f"{k:40s} {v:.4g}" if isinstance(v, float) else f"{k:40s} {v}")
