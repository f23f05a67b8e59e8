"""Real-time benchmark: `python benchmarks/bench_realtime.py [SECONDS]` (the same as
`gbtest bench realtime --seconds SECONDS`): with and without the real-time settings, idle
and with a competing load."""

import sys
from pathlib import Path

from gbtest.bench.realtime import bench_realtime, print_realtime

if __name__ == "__main__":
    root = Path(__file__).resolve().parent.parent
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    print_realtime(bench_realtime(root / "scenarios" / "part_load_upshifts.toml", seconds))
