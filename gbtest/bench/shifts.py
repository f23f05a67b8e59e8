"""Shift quality over the suite's closed-loop shifts (``gbtest bench shifts``): each shift's
inertia phase and peak jerk beside what a production calibration of this gearbox class does
(issue 15's figures; docs/hydraulics.md §2.3, §3). Figures, never asserted: the scenarios'
own limits are what the suite checks.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from gbtest.hydraulics.actuation import SELECTOR_CODE
from gbtest.run.runner import run_scenario
from gbtest.scenario.load import load_scenario
from gbtest.schema import Json
from gbtest.scoring.expectations import jerk
from gbtest.scoring.kpis import driver_pedal
from gbtest.scoring.shift_limits import shift_limits
from gbtest.trace import Trace

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = (
    "part_load_upshifts", "full_load_upshifts", "kickdown_launch", "paper_n12_closed_loop",
    "tip_in", "tip_out", "coast_downshifts", "braking_downshifts", "garage_n_d",
)  # fmt: skip
IDLE_LEVER = (SELECTOR_CODE["P"], SELECTOR_CODE["N"])
LAUNCH_S = 1.5  # a launch's jerk is looked for this long after the pedal goes down (s)
STANDING_MPS = 1.5  # the car stands (or creeps) below this speed
KINDS = ("up_part", "up_full", "up_off", "down", "launch")
# a drive-away after a garage shift: < 15 m/s³ (issue 15; docs/hydraulics.md §3: N->1 10,
# sport 15) [E]; the shifts' targets are their limits in reference/scoring.toml
LAUNCH_PEAK_JERK = 15.0


def targets(kind: str) -> tuple[tuple[float, float] | None, float | None]:
    """(inertia phase s, peak jerk m/s³) a kind is held to: [shift_limits] of the scoring
    file (launch: LAUNCH_PEAK_JERK)."""
    if kind == "launch":
        return None, LAUNCH_PEAK_JERK
    limits = {lim.kpi: lim for lim in shift_limits().get(kind, ())}
    slip, jerk_lim = limits.get("slip_s"), limits.get("peak_jerk")
    window = (slip.lo or 0.0, slip.hi) if slip is not None else None
    return window, jerk_lim.hi if jerk_lim is not None else None


@dataclass
class ShiftRow:
    scenario: str
    shift: str  # "1-2"
    kind: str  # up_part | up_full | up_off | down | launch
    pedal: float  # at the command (its kind is by the least pedal until synchronisation)
    inertia_s: float | None
    peak_jerk: float | None  # m/s³, its size
    shift_s: float | None


@dataclass
class KindSummary:
    count: int
    inertia_s: tuple[float, float] | None  # shortest and longest
    peak_jerk_max: float | None
    target_inertia_s: tuple[float, float] | None
    target_peak_jerk: float | None


def _num(v: object) -> float | None:
    return float(v) if isinstance(v, int | float) else None


def shift_table(names: tuple[str, ...] = SCENARIOS) -> list[ShiftRow]:
    """One row per shift of the named scenarios."""
    rows: list[ShiftRow] = []
    for name in names:
        res = run_scenario(load_scenario(ROOT / "scenarios" / f"{name}.toml"))
        for sh in res.shifts:
            at = _num(sh.get("pedal")) or 0.0
            frm, to = str(sh["frm"]), str(sh["to"])
            peak = _num(sh.get("peak_jerk"))
            rows.append(ShiftRow(name, f"{frm}-{to}", str(sh["kind"]), at,
                                 _num(sh.get("slip_s")), None if peak is None else abs(peak),
                                 _num(sh.get("shift_s"))))  # fmt: skip
        rows += launch_rows(name, res.trace, [_num(sh["t_command"]) or 0.0 for sh in res.shifts])
    return sorted(rows, key=lambda r: (names.index(r.scenario), r.kind != "launch"))


def launch_rows(name: str, trace: Trace, shift_commands: list[float]) -> list[ShiftRow]:
    """A row per drive-away: the pedal goes down while the car stands in a driving gear; its
    peak jerk up to the first upshift's command or LAUNCH_S later."""
    t, pedal, v = trace["t"], driver_pedal(trace), trace["v/vehicle"]
    j = np.abs(jerk(t, trace["a/vehicle"]))
    lever = trace["in/selector"]
    rows = []
    down = np.flatnonzero((pedal[1:] > 0.05) & (pedal[:-1] <= 0.05)) + 1
    for i in (int(k) for k in down):
        if abs(v[i]) > STANDING_MPS or round(lever[i]) in IDLE_LEVER:  # rolling, or in P/N
            continue
        t0 = float(t[i])
        t1 = min([c for c in shift_commands if c > t0] + [t0 + LAUNCH_S])
        win = (t >= t0) & (t <= t1)
        at = float(pedal[min(i + 10, len(t) - 1)])
        rows.append(ShiftRow(name, "launch", "launch", at, None, float(j[win].max()), None))
    return rows


def summarise(rows: list[ShiftRow]) -> dict[str, KindSummary]:
    out: dict[str, KindSummary] = {}
    for kind in KINDS:
        window, jerk_max = targets(kind)
        sel = [r for r in rows if r.kind == kind]
        if not sel:
            continue
        inertia = [r.inertia_s for r in sel if r.inertia_s is not None]
        jerks = [r.peak_jerk for r in sel if r.peak_jerk is not None]
        out[kind] = KindSummary(
            len(sel), (min(inertia), max(inertia)) if inertia else None,
            max(jerks) if jerks else None, window, jerk_max,
        )  # fmt: skip
    return out


def bench_shifts() -> Json:
    """The table and, per kind, the range of inertia phases and the largest jerk."""
    rows = shift_table()
    return {"shifts": [asdict(r) for r in rows],
            **{k: asdict(v) for k, v in summarise(rows).items()}}  # fmt: skip


def print_shifts(rows: list[ShiftRow]) -> None:
    print(f"{'scenario':24s} {'shift':6s} {'kind':8s} {'pedal':>5s} {'inertia s':>9s} "
          f"{'jerk m/s³':>9s} {'shift s':>7s}")  # fmt: skip

    def shown(v: float | None, fmt: str) -> str:
        return "-" if v is None else format(v, fmt)

    for r in rows:
        print(f"{r.scenario:24s} {r.shift:6s} {r.kind:8s} {r.pedal:5.2f} "
              f"{shown(r.inertia_s, '.3f'):>9s} {shown(r.peak_jerk, '.1f'):>9s} "
              f"{shown(r.shift_s, '.3f'):>7s}")  # fmt: skip
    print()
    for kind, k in summarise(rows).items():
        got = "-" if k.inertia_s is None else f"{k.inertia_s[0]:.2f}-{k.inertia_s[1]:.2f} s"
        w = k.target_inertia_s
        want = "-" if w is None else f"{w[0]:.1f}-{w[1]:.1f} s"
        jt = "-" if k.target_peak_jerk is None else f"{k.target_peak_jerk:g}"
        print(
            f"{kind:8s} {k.count:3d} shifts: inertia {got} (production {want}); "
            f"peak jerk up to {shown(k.peak_jerk_max, '.1f')} m/s³ (production < {jt})"
        )
