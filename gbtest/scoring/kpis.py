"""Shift-quality KPIs, per shift, from a run's trace (docs/hydraulics.md §3).

A shift runs from its command (the controller's target gear; open loop: the old gear
letting go) to synchronisation (the new gear's elements all stuck, and held for the minimum
dwell of ``reference/scoring.toml``). The ratio is
i = w_in / w_out; its move from the old to the new gear's ratio marks the inertia phase.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from gbtest.mechanics.gearbox import Gearbox, gearbox_of
from gbtest.mechanics.network import Network
from gbtest.schema import Json
from gbtest.scoring.expectations import blocked, gear_track, jerk, settings, shift_times

RPM = 2.0 * np.pi / 60.0

DEFINITIONS = {
    "reaction_s": "command to the start of the ratio change (5 % of the way to the new ratio)",
    "shift_s": "command to synchronisation (the new gear's elements all stuck)",
    "slip_s": "inertia phase: the ratio moving from 10 % to 90 % of the way to the new ratio",
    "peak_jerk": "largest |da/dt| of the 10 Hz low-pass filtered vehicle acceleration, m/s³",
    "accel_p2p": "peak-to-peak vehicle acceleration in the shift window, m/s²",
    "torque_hole": "acceleration before the command minus its minimum before the inertia "
    "phase ends, m/s²",
    "lockup_overshoot": "acceleration peak at synchronisation above the level after it, m/s²",
    "flare_rpm": "turbine speed above the old gear's (upshift) or new gear's (downshift) "
    "synchronous speed, rpm",
    "tie_up_s": "time torque-carrying elements together block the gearbox, s (the planned "
    "overlap of a hand-over included)",
    "overlap_s": "the part of tie_up_s within the planned overlap ([tie_up] overlap_s), s",
    "excess_tie_up_s": "tie_up_s beyond the planned overlap: elements fighting each other, s",
    "lockin_jerk": "largest |da/dt| near synchronisation (the lock-in), m/s³",
    "oncoming_peak_bar": "highest pressure of the on-coming element(s) from the command to "
    "synchronisation, bar",
    "slip_energy_j": "per element: integral of |torque x slip speed|, J",
    "peak_slip_power_w": "per element: largest |torque x slip speed|, W",
    "pedal": "the driver's pedal as the shift was commanded, 0..1",
    "kind": "the shift's type, by its gears and the least pedal from the command to "
    "synchronisation ([shift_types] of reference/scoring.toml): up_part, up_full, up_off (a "
    "lift-off, tip-out or coast upshift), down",
}
# the unit of each numeric KPI, for the messages of a limit it breaks
UNITS = {"reaction_s": "s", "shift_s": "s", "slip_s": "s", "peak_jerk": "m/s³",
         "accel_p2p": "m/s²", "torque_hole": "m/s²", "lockup_overshoot": "m/s²",
         "flare_rpm": "rpm", "tie_up_s": "s", "overlap_s": "s", "excess_tie_up_s": "s",
         "lockin_jerk": "m/s³"}  # fmt: skip


@dataclass
class ShiftKpis:
    frm: str
    to: str
    t_command: float
    shift_s: float
    reaction_s: float | None
    slip_s: float | None
    peak_jerk: float
    accel_p2p: float
    torque_hole: float
    lockup_overshoot: float
    flare_rpm: float
    tie_up_s: float
    overlap_s: float
    excess_tie_up_s: float
    lockin_jerk: float
    oncoming_peak_bar: dict[str, float] = field(default_factory=dict)
    slip_energy_j: dict[str, float] = field(default_factory=dict)
    peak_slip_power_w: dict[str, float] = field(default_factory=dict)
    pedal: float = 0.0
    kind: str = ""

    def as_dict(self) -> Json:
        return asdict(self)


def slip_energy(t: np.ndarray, tau: np.ndarray, w_rel: np.ndarray) -> tuple[float, float]:
    """Energy (J) and peak power (W) an element dissipates: P = |tau * w_rel|."""
    p = np.abs(tau * w_rel)
    if len(t) < 2:
        return 0.0, float(p.max(initial=0.0))
    return float(np.trapezoid(p, t)), float(p.max())


def _fraction_time(
    t: np.ndarray, ratio: np.ndarray, r0: float, r1: float, frac: float
) -> float | None:
    """First instant the ratio has moved ``frac`` of the way from r0 to r1."""
    moved = (ratio - r0) / (r1 - r0)
    hit = np.flatnonzero(moved >= frac)
    return float(t[hit[0]]) if len(hit) else None


def shift_kind(frm: str, to: str, pedal: float) -> str:
    """A shift's type for its limits: by its gears and the driver's pedal (the least it was
    from the command to synchronisation)."""
    if not (frm.isdigit() and to.isdigit()):
        return "garage"
    if int(to) < int(frm):
        return "down"
    types = settings()["shift_types"]
    if pedal <= types["off_pedal"]:
        return "up_off"
    return "up_full" if pedal >= types["full_pedal"] else "up_part"


def driver_pedal(trace: dict[str, np.ndarray]) -> np.ndarray:
    """The driver's pedal: in closed loop beside the engine's filtered one (``in/pedal``)."""
    if "driver/pedal" in trace:
        return trace["driver/pedal"]
    return trace.get("in/pedal", np.zeros_like(trace["t"]))


def shift_kpis(trace: dict[str, np.ndarray], net: Network) -> list[ShiftKpis]:
    """The KPIs of every completed shift between driving gears (garage shifts left out)."""
    gb = gearbox_of(net)
    t = trace["t"]
    if "a/vehicle" not in trace or len(t) < 16:
        return []
    a = trace["a/vehicle"]
    j = np.abs(jerk(t, a))
    cfg = settings()["kpi"]
    after_s, pre_s = cfg["window_after_s"], cfg["pre_s"]
    post_s, near_s = cfg["post_s"], cfg["near_sync_s"]
    planned = settings()["tie_up"]["overlap_s"]
    tied = blocked(trace, net)  # once per run: the tie-up time of every shift reads it
    dt = float(np.median(np.diff(t)))
    elements = _shift_elements(gb)
    w_in, w_out = trace[f"w/{gb.input}"], trace[f"w/{gb.output}"]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(np.abs(w_out) > 1.0, w_in / w_out, np.nan)
    out: list[ShiftKpis] = []
    forward = sorted((g for g in gb.gears if g.isdigit()), key=int)
    pedal = driver_pedal(trace)
    track = gear_track(trace)  # once: every pair of gears looks for its shifts in it
    for frm in forward:
        for to in forward:
            if abs(int(frm) - int(to)) != 1:
                continue
            r0, r1 = gb.ratio(frm), gb.ratio(to)
            for t0, dur in shift_times(trace, frm, to, track):
                t_sync = t0 + dur
                win = (t >= t0) & (t <= t_sync + after_s)
                shift = (t >= t0) & (t <= t_sync)
                tw, rw = t[shift], ratio[shift]
                t05 = _fraction_time(tw, rw, r0, r1, 0.05)
                t10 = _fraction_time(tw, rw, r0, r1, 0.10)
                t90 = _fraction_time(tw, rw, r0, r1, 0.90)
                pre = (t >= t0 - pre_s) & (t < t0)
                a_pre = float(a[pre].mean()) if pre.any() else float(a[win][0])
                torque_phase = (t >= t0) & (t <= (t90 if t90 is not None else t_sync))
                post = (t > t_sync + post_s[0]) & (t <= t_sync + post_s[1])
                a_post = float(a[post].mean()) if post.any() else float(a[win][-1])
                near_sync = (t >= t_sync - near_s[0]) & (t <= t_sync + near_s[1])
                at = float(pedal[min(int(np.searchsorted(t, t0)), len(t) - 1)])
                # the load a shift is judged by is the least it saw: an upshift the driver
                # lifts off through is a power-off one, whatever the pedal as it began
                least = float(pedal[shift].min()) if shift.any() else at
                sync_rpm = r0 if int(to) > int(frm) else r1
                flare = np.max((w_in - sync_rpm * w_out)[shift], initial=0.0) / RPM
                energy: dict[str, float] = {}
                peak: dict[str, float] = {}
                for e in net.friction:
                    if f"tau/{e.name}" not in trace or e.name not in elements:
                        continue
                    wa = trace[f"w/{net.shafts[e.a].name}"] if e.a >= 0 else 0.0
                    w_rel = trace[f"w/{net.shafts[e.b].name}"] - wa
                    en, pk = slip_energy(
                        t[win], trace[f"tau/{e.name}"][win], np.asarray(w_rel)[win]
                    )
                    if en > 1e-3:
                        energy[e.name], peak[e.name] = round(en, 3), round(pk, 3)
                tie = float(np.count_nonzero(tied & win) * dt)
                out.append(
                    ShiftKpis(
                        frm, to, t0, dur,
                        None if t05 is None else t05 - t0,
                        None if t10 is None or t90 is None else t90 - t10,
                        float(j[win].max()),
                        float(a[win].max() - a[win].min()),
                        max(a_pre - float(a[torque_phase].min()), 0.0),
                        max(float(a[near_sync].max()) - a_post, 0.0),
                        float(max(flare, 0.0)),
                        tie, min(tie, planned), max(tie - planned, 0.0),
                        float(j[near_sync].max()) if near_sync.any() else 0.0,
                        {e: round(float(trace[f"p/{e}"][shift].max()) / 1e5, 4)
                         for e in sorted(set(gb.engaged(to)) - set(gb.engaged(frm)))
                         if f"p/{e}" in trace},
                        energy, peak, at, shift_kind(frm, to, least),
                    )
                )  # fmt: skip
    return sorted(out, key=lambda k: k.t_command)


def _shift_elements(gb: Gearbox) -> set[str]:
    return {e for g in gb.gears.values() for e in g.elements}
