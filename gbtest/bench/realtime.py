"""``gbtest bench realtime``: the closed loop paced to the wall clock at 1 kHz, with and
without the real-time settings (gbtest.run.realtime), on an otherwise idle machine and with
a competing load on another CPU (a busy process this benchmark starts and stops itself).
Figures, never asserted in tests."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from gbtest.run.closed_loop import ClosedLoop, LoopOptions
from gbtest.run.realtime import RtSettings, loop_cpu
from gbtest.scenario.load import load_scenario
from gbtest.schema import Entry, Json

SHOWN = ("deadline_miss_pct", "p50_lateness_ms", "p99_lateness_ms", "max_lateness_ms",
         "max_lateness_at_s", "p99_step_ms", "steal_ms")  # fmt: skip


def _load(away_from: int | None) -> subprocess.Popen[bytes]:
    """A process that keeps one CPU busy: another than the loop's where it can."""
    proc = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    cpus = set(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else set()
    others = cpus - {away_from} if away_from is not None else set()
    if others:
        os.sched_setaffinity(proc.pid, {min(others)})
    return proc


def _run(scenario: Path, seconds: float, rt: RtSettings) -> Json:
    sc = load_scenario(scenario)
    loop = ClosedLoop(sc.network, sc.inputs, LoopOptions(sc.calibration, rt=rt))
    loop.run(seconds, realtime=True)
    stats = loop.realtime_stats() or {}
    return {k: stats[k] for k in SHOWN} | {"applied": stats.get("settings", {})}


def bench_realtime(
    scenario: Path, seconds: float, load: bool = True, settings: str = "both"
) -> Json:
    """Each combination of settings (off, on; ``settings``: both or one) and load (none,
    one busy process)."""
    runs = []
    chosen = [(n, rt) for n, rt in (("off", RtSettings.off()), ("on", RtSettings()))
              if settings in ("both", n)]  # fmt: skip
    for loaded in (False, True) if load else (False,):
        for name, rt in chosen:
            # the loop's CPU with the settings on is the last one: the load goes elsewhere
            busy = _load(loop_cpu(RtSettings())) if loaded else None
            try:
                runs.append({"settings": name, "load": loaded, **_run(scenario, seconds, rt)})
            finally:
                if busy is not None:
                    busy.kill()
                    busy.wait()
    return {"scenario": str(scenario), "seconds": seconds, "cpus": os.cpu_count(), "runs": runs}


def print_realtime(res: Entry) -> None:
    print(f"{res['scenario']}: {res['seconds']:g} s per run at 1 kHz, {res['cpus']} CPUs")
    print(f"{'settings':<9}{'load':<6}{'misses %':>9}{'p50 ms':>9}{'p99 ms':>9}{'max ms':>9}"
          f"{'max at s':>9}{'p99 step':>9}{'stolen':>9}  ran with")  # fmt: skip
    for r in res["runs"]:
        got = r["applied"]
        ran = ", ".join(f"{k} {v}" for k, v in got.items() if v and k != "refused")
        refused = "; ".join(got.get("refused", []))
        refused = f" (left out: {refused})" if refused else ""
        print(f"{r['settings']:<9}"
              f"{'busy' if r['load'] else '-':<6}{r['deadline_miss_pct']:>9.3f}"
              f"{r['p50_lateness_ms']:>9.3f}{r['p99_lateness_ms']:>9.3f}"
              f"{r['max_lateness_ms']:>9.3f}{r['max_lateness_at_s']:>9.2f}"
              f"{r['p99_step_ms']:>9.3f}{_ms(r['steal_ms']):>9}"
              f"  {ran or 'none'}{refused}")  # fmt: skip


def _ms(v: float | None) -> str:
    """The hypervisor's share, ms ("-" where the kernel does not say)."""
    return "-" if v is None else f"{v:.0f} ms"
