"""Identification benchmark: `python benchmarks/identify.py` (as `gbtest bench identify`)."""

from pathlib import Path

from gbtest.bench.identify import bench_identify, print_identify

if __name__ == "__main__":
    root = Path(__file__).resolve().parent.parent
    print_identify(bench_identify(root / "scenarios" / "paper_n12.toml"))
