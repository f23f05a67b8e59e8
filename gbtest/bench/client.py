"""``python -m gbtest.bench.client REPORT ARGS...``: gbtest's command line with ARGS, as a user
runs it, and what its process (the client: it loads the variants, hands them out, takes the
results and writes the reports) took of memory, written to REPORT as JSON when it ends.

The client's own figures only: the workers are other processes (``-j``'s pool, a
LocalCluster's nannies), whose memory ``getrusage(RUSAGE_SELF)`` does not count; a
LocalCluster's scheduler runs in the client and is counted. A thread samples the resident
size; the moment the run folder's journal gets its first line is when the variants had been
loaded and the first one had finished, so the size then is what the inputs cost, and the
peak beyond it what running and reporting added.
"""

from __future__ import annotations

import json
import os
import resource
import runpy
import sys
import threading
import time
from pathlib import Path

from gbtest.report.entries import JOURNAL

SAMPLE_S = 0.05


def rss_kb() -> int | None:
    """This process's resident size now (None where /proc does not say)."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return None
    return pages * os.sysconf("SC_PAGE_SIZE") // 1024


def peak_rss_kb() -> int:
    """This process's peak resident size so far (getrusage: KiB on Linux, bytes on macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak // 1024 if sys.platform == "darwin" else peak


class Sampler(threading.Thread):
    def __init__(self, out: Path | None) -> None:
        super().__init__(daemon=True)
        self.journal = out / JOURNAL if out is not None else None
        self.t0 = time.perf_counter()
        self.first_s: float | None = None  # when the journal got its first line
        self.rss_first_kb: int | None = None
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.wait(SAMPLE_S):
            if self.first_s is None and self.journal is not None and _has_line(self.journal):
                self.first_s = time.perf_counter() - self.t0
                self.rss_first_kb = rss_kb()


def _has_line(path: Path) -> bool:
    try:
        with path.open("rb") as f:
            return b"\n" in f.read(1 << 16)
    except OSError:
        return False


def _out(args: list[str]) -> Path | None:
    return Path(args[args.index("--out") + 1]) if "--out" in args[:-1] else None


def main(argv: list[str]) -> int:
    report, args = Path(argv[0]), argv[1:]
    sampler = Sampler(_out(args))
    sampler.start()
    code = 0
    sys.argv = ["gbtest", *args]
    try:
        # run as `python -m gbtest` runs it (the command line is above the benchmarks: it is
        # run here, not imported)
        runpy.run_module("gbtest", run_name="__main__", alter_sys=True)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    finally:
        sampler.stop.set()
        wall = time.perf_counter() - sampler.t0
        figures = {
            "exit_code": code,
            "wall_s": wall,
            "first_result_s": sampler.first_s,
            "peak_rss_kb": peak_rss_kb(),
            "rss_at_first_result_kb": sampler.rss_first_kb,
        }
        report.write_text(json.dumps(figures))
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
