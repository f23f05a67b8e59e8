"""Verdicts: a scenario's expectations checked against its trace and events."""

from __future__ import annotations

import difflib
from collections.abc import Callable, Collection
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
import scipy

from gbtest.can.dbc import gear_of_code
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.network import Network
from gbtest.paths import reference_file
from gbtest.scenario.model import EventExpectation, Scenario
from gbtest.schema import Errors, read_toml
from gbtest.scoring.results import CheckResult, failures_of
from gbtest.units import signal_unit

Event = tuple[float, str, str, str]  # t, element, old mode, new mode (one definition)


@cache
def settings() -> dict[str, Any]:  # reference/scoring.toml: tables by name, read unchecked
    return read_toml(reference_file("scoring.toml"), None)


def gear_name(code: float) -> str:
    """gear/actual code -> name ('-' while shifting)."""
    if np.isnan(code):
        return "-"
    return "R" if code < -0.5 else "N" if abs(code) < 0.5 else str(round(code))


def jerk(t: np.ndarray, a: np.ndarray) -> np.ndarray:
    """da/dt of the low-pass filtered vehicle acceleration, m/s³."""
    if len(t) < 16:
        return np.zeros_like(a)
    fs = 1.0 / float(np.median(np.diff(t)))
    sos = scipy.signal.butter(2, settings()["jerk"]["filter_hz"], fs=fs, output="sos")
    return np.asarray(np.gradient(scipy.signal.sosfiltfilt(sos, a), t))


def emergency_entry(trace: dict[str, np.ndarray]) -> float | None:
    em = trace.get("egs/emergency")
    if em is None:
        return None
    hit = np.flatnonzero(em > 0.5)
    return float(trace["t"][hit[0]]) if len(hit) else None


def gear_names(codes: np.ndarray) -> list[str]:
    """``gear_name`` of every sample, each distinct code named once (a trace holds a few)."""
    return list(_named(codes, gear_name))


def _named(codes: np.ndarray, name: Callable[[float], str]) -> np.ndarray:
    """The name of every sample as an array (of str objects), each distinct code named
    once: codes that compare equal get one name, and NaN one of its own."""
    distinct, index = np.unique(np.asarray(codes, dtype=float), return_inverse=True)
    return np.array([name(float(c)) for c in distinct], dtype=object)[index.ravel()]


@dataclass(frozen=True)
class GearTrack:
    """A trace's gears, named once for every shift looked for in it."""

    actual: np.ndarray  # gear_name of gear/actual, per sample
    target: np.ndarray | None  # the controller's target gear per sample (None: open loop)
    held: list[tuple[int, str]]  # (first sample, gear) of every gear reached and then held


def gear_track(trace: dict[str, np.ndarray]) -> GearTrack:
    t = trace["t"]
    actual = _named(trace["gear/actual"], gear_name)
    target = None
    if "egs/gear_target" in trace:
        target = _named(trace["egs/gear_target"], lambda c: gear_of_code(round(c)))
    return GearTrack(actual, target, _held(t, actual, settings()["gear_sequence"]["min_dwell_s"]))


def _held(t: np.ndarray, names: np.ndarray, dwell: float) -> list[tuple[int, str]]:
    """(first sample, gear) of each run of one gear held for at least ``dwell`` (or to the
    end), in time order: a momentary lock inside a shift is not synchronisation."""
    n = len(names)
    if n == 0:
        return []
    first = np.concatenate(([0], np.flatnonzero(names[1:] != names[:-1]) + 1))
    last = np.concatenate((first[1:] - 1, [n - 1]))
    return [(int(i), str(names[i])) for i, j in zip(first, last, strict=True)
            if names[i] != "-" and (t[j] - t[i] >= dwell or j == n - 1)]  # fmt: skip


def shift_times(
    trace: dict[str, np.ndarray], frm: str, to: str, track: GearTrack | None = None
) -> list[tuple[float, float]]:
    """(command instant, shift time) of every shift frm -> to (``track``: the trace's
    gears, where the caller looks for several shifts)."""
    t = trace["t"]
    g = track if track is not None else gear_track(trace)
    actual = g.actual
    out: list[tuple[float, float]] = []
    if g.target is not None:
        target = g.target
        starts = np.flatnonzero((target[1:] == to) & (target[:-1] == frm)) + 1
    else:  # open loop: the old gear lets go
        starts = np.flatnonzero((actual[:-1] == frm) & (actual[1:] != frm)) + 1
    held = g.held
    by_sync: dict[int, int] = {}
    commanded = g.target is not None
    for i in starts.tolist():
        # The shift ends where the next gear is held; it is this shift only if that gear is
        # the new one. Of several starts before one synchronisation, a controller's last
        # command counts (the ones before were withdrawn); open loop, the first letting go
        # (a momentary re-lock of the old gear is part of the same shift).
        nxt = next(((j, gear) for j, gear in held if j >= i and gear != frm), None)
        if nxt is not None and nxt[1] == to and (commanded or nxt[0] not in by_sync):
            by_sync[nxt[0]] = i
    for j, i in sorted(by_sync.items()):
        out.append((float(t[i]), float(t[j] - t[i])))
    return out


def _blocked(
    trace: dict[str, np.ndarray], net: Network
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Per sample: do the torque-carrying shift elements together block the gearbox (the
    input cannot turn)? With the carrying set as bits of ``names``. An element whose piston
    sits on its back stop (``x/<element>`` <= 0, where the trace has it) only drags: its
    torque is the open pack's viscous drag, above the threshold in cold oil (F at -20 °C:
    20 N·m), and no clamped pack fighting the others."""
    cfg = settings()["tie_up"]
    gb = gearbox_of(net)
    shift_elements = sorted({e for g in gb.gears.values() for e in g.elements})
    names = [e.name for e in net.friction if e.name in shift_elements]
    if not names:
        n = len(trace["t"])
        return np.zeros(n, dtype=bool), np.zeros(n, dtype=int), names

    def carries(n: str) -> np.ndarray:
        loaded: np.ndarray = np.abs(trace[f"tau/{n}"]) > cfg["torque_nm"]
        return loaded & (trace[f"x/{n}"] > 0.0) if f"x/{n}" in trace else loaded

    carrying = np.column_stack([carries(n) for n in names])
    keys = carrying @ (1 << np.arange(len(names)))
    blocked_of: dict[int, bool] = {}
    inp = net.index[gb.input]

    def blocked(key: int) -> bool:
        if key not in blocked_of:
            stuck = [names[k] for k in range(len(names)) if key >> k & 1]
            rows = [net.constraint_row(c.coefs) for c in net.constraints]
            rows += [net.friction_row(net.element(n)) for n in stuck]
            ns = scipy.linalg.null_space(np.array(rows, dtype=float).reshape(len(rows), net.n))
            blocked_of[key] = bool(ns.size == 0 or np.all(np.abs(ns[inp]) < 1e-9))
        return blocked_of[key]

    bad = np.array([blocked(int(k)) for k in keys], dtype=bool)
    return bad, keys, names


def blocked(trace: dict[str, np.ndarray], net: Network) -> np.ndarray:
    """Per sample: do loaded shift elements together block the gearbox (a tie-up)?"""
    return _blocked(trace, net)[0]


def tie_ups(trace: dict[str, np.ndarray], net: Network) -> list[tuple[float, float, str]]:
    """(start, duration, elements) of each interval where torque-carrying shift elements
    together block the gearbox, longer than the allowed overlap."""
    cfg = settings()["tie_up"]
    bad, keys, names = _blocked(trace, net)
    t = trace["t"]
    out: list[tuple[float, float, str]] = []
    edges = np.flatnonzero(np.diff(np.r_[0, bad.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        dur = float(t[b - 1] - t[a])
        if dur > cfg["max_s"]:
            els = {names[k] for i in range(a, b) for k in range(len(names)) if keys[i] >> k & 1}
            out.append((float(t[a]), dur, "+".join(sorted(els))))
    return out


def check_signals(sc: Scenario, signals: Collection[str]) -> None:
    """The signals the limits name are in the trace (``signals``: its names); else one line
    each, with the nearest names, not the whole list."""
    errs = Errors(sc.file)
    for i, lim in enumerate(sc.expect.limits):
        if lim.signal in signals:
            continue
        near = difflib.get_close_matches(lim.signal, sorted(signals), n=3, cutoff=0.5)
        listed = f"{', '.join(near[:-1])} or {near[-1]}" if len(near) > 1 else "".join(near)
        hint = f"did you mean {listed}? " if near else ""
        errs.add(f"expect.limit[{i}].signal", f"unknown signal {lim.signal!r}; {hint}a run's "
                 f"trace has {len(signals)} signals ({_kinds(signals)})")  # fmt: skip
    errs.raise_any()


def _kinds(signals: Collection[str]) -> str:
    """The prefixes of the signal names: p/, w/, ..."""
    return " ".join(sorted({f"{s.split('/', 1)[0]}/" for s in signals if "/" in s}))


JERK = "|jerk|"  # the derived signal max_jerk checks


def signal_values(trace: dict[str, np.ndarray], name: str) -> np.ndarray | None:
    """A trace signal, or one the checks derive from it (``|jerk|``: the magnitude of the
    filtered vehicle jerk, m/s³); None where the trace cannot give it."""
    if name == JERK:
        return abs_jerk(trace) if "a/vehicle" in trace else None
    return trace.get(name)


def abs_jerk(trace: dict[str, np.ndarray]) -> np.ndarray:
    """|jerk| of the run's vehicle acceleration (``a/vehicle``), m/s³."""
    return np.asarray(np.abs(jerk(trace["t"], trace["a/vehicle"])))


def check_expectations(
    sc: Scenario,
    trace: dict[str, np.ndarray],
    gear_sequence: list[str],
    events: list[Event],
    net: Network,
) -> list[str]:
    """Failures, one sentence each; an empty list is a pass."""
    return failures_of(expectation_checks(sc, trace, gear_sequence, events, net))


def expectation_checks(
    sc: Scenario,
    trace: dict[str, np.ndarray],
    gear_sequence: list[str],
    events: list[Event],
    net: Network,
) -> list[CheckResult]:
    """Each expectation of the scenario checked, passed or failed, in the file's order of
    kinds: gear sequence, events, limits, shifts, jerk, emergency, tie-ups."""
    out: list[CheckResult] = []
    ex = sc.expect
    if ex.gear_sequence is not None:
        seen = " ".join(gear_sequence) or "none"
        bad = gear_sequence != ex.gear_sequence
        out.append(CheckResult(
            "gear_sequence", " ".join(ex.gear_sequence), seen,
            [f"gear sequence {gear_sequence}, expected {ex.gear_sequence}"] if bad else [],
            ex.ids.get("gear_sequence"), "gear/actual",
        ))  # fmt: skip
    for ev in ex.events:
        name = net.element(ev.element).name  # checked before the run (scenario.checks)
        hits = [t for t, el, _, new in events if el == name and new == ev.to]
        inside = [t for t in hits if ev.after <= t <= ev.before]
        seen = ", ".join(f"{t:.3f} s" for t in hits) or "never"
        window = f"[{ev.after:g}, {ev.before:g}] s"
        fails = [] if inside else [f"{ev.element} -> {ev.to} expected in {window}, seen {seen}"]
        when = inside[0] if inside else min(hits, key=lambda t: _distance(t, ev), default=None)
        out.append(CheckResult(
            f"event {ev.element} -> {ev.to}", f"in {window}", seen, fails, ev.id,
            f"mode/{name}", window=(ev.after, ev.before), t=when, unit="s",
        ))  # fmt: skip
    t = trace["t"]
    check_signals(sc, trace.keys())
    for lim in ex.limits:
        unit = lim.unit or signal_unit(lim.signal)
        out.append(_limit(t, trace[lim.signal], f"limit {lim.signal}", lim.signal, lim.min,
                          lim.max, lim.after, lim.before, unit, lim.scale, lim.id))  # fmt: skip
    track = gear_track(trace) if ex.shifts else None
    for sh in ex.shifts:
        name, expected = f"shift {sh.frm}->{sh.to}", f"{sh.min_s:g} to {sh.max_s:g} s"
        shifts = shift_times(trace, sh.frm, sh.to, track)
        if not shifts:
            out.append(CheckResult(name, expected, "none completed",
                                   [f"no shift {sh.frm}->{sh.to} completed"], sh.id))  # fmt: skip
        for start, dur in shifts:
            fails = [] if sh.min_s <= dur <= sh.max_s else [
                f"shift {sh.frm}->{sh.to} at {start:.2f} s took {dur:.3f} s, expected "
                f"{sh.min_s:g} to {sh.max_s:g} s"
            ]  # fmt: skip
            out.append(CheckResult(
                f"{name} at {start:.2f} s", expected, f"{dur:.3f} s", fails, sh.id,
                window=(start, start + dur), t=start + dur, value=dur, unit="s",
            ))  # fmt: skip
    if ex.max_jerk is not None and "a/vehicle" in trace:
        j = ex.max_jerk
        out.append(_limit(t, abs_jerk(trace), "max_jerk", JERK, None, j.max, j.after, j.before,
                          "m/s³", 1.0, j.id or ex.ids.get("max_jerk")))  # fmt: skip
    out += _emergency(sc, trace)
    if ex.no_tie_up:
        found = tie_ups(trace, net)
        seen = "; ".join(f"{els} at {start:.2f} s for {dur:.2f} s" for start, dur, els in found)
        out.append(CheckResult(
            "no tie-up", f"no blocking longer than {settings()['tie_up']['max_s']:g} s",
            seen or "none",
            [f"tie-up of {els} at {start:.2f} s for {dur:.2f} s" for start, dur, els in found],
            ex.ids.get("no_tie_up"),
            window=(found[0][0], found[0][0] + found[0][1]) if found else None,
            t=found[0][0] if found else None,
        ))  # fmt: skip
    return out


def _distance(t: float, ev: EventExpectation) -> float:
    return max(ev.after - t, t - ev.before, 0.0)


def _limit(
    t: np.ndarray,
    y_all: np.ndarray,
    name: str,
    signal: str,
    lo: float | None,
    hi: float | None,
    after: float,
    before: float,
    unit: str = "",
    scale: float = 1.0,
    requirement: str | None = None,
) -> CheckResult:
    """Where the signal leaves [lo, hi] (SI) in the window, said in ``unit`` (``scale`` SI
    per unit: the unit the scenario wrote its bounds in)."""
    sel = (t >= after) & (t <= before)
    y = y_all[sel]
    window = f"[{after:g}, {before:g}] s"
    u = f" {unit}" if unit else ""
    bounds = [f"min {lo / scale:g}{u}"] if lo is not None else []
    bounds += [f"max {hi / scale:g}{u}"] if hi is not None else []
    check = CheckResult(name, f"{' and '.join(bounds)} in {window}", "", [], requirement,
                        signal, lo, hi, (after, before), unit=unit, scale=scale)  # fmt: skip
    label = signal
    if y.size == 0:
        check.measured, check.failures = "no samples", [f"{label}: no samples in {window}"]
        return check
    if np.isnan(y).any():
        check.measured = "not a number"
        check.failures = [f"{label} is not a number in {window} (the run diverged?)"]
        return check
    ts = t[sel]
    k_hi, k_lo = int(np.argmax(y)), int(np.argmin(y))
    if hi is not None and float(y[k_hi]) > hi:
        check.failures.append(f"{label} = {y[k_hi] / scale:.4g}{u} at {ts[k_hi]:.3f} s exceeds "
                              f"max {hi / scale:g}{u}")  # fmt: skip
    if lo is not None and float(y[k_lo]) < lo:
        check.failures.append(f"{label} = {y[k_lo] / scale:.4g}{u} at {ts[k_lo]:.3f} s is below "
                              f"min {lo / scale:g}{u}")  # fmt: skip
    # the worst value: the one beyond a bound, else the one nearest a bound
    over = (float(y[k_hi]) - hi) if hi is not None else -np.inf
    under = (lo - float(y[k_lo])) if lo is not None else -np.inf
    k = k_hi if over >= under else k_lo
    check.t, check.value = float(ts[k]), float(y[k])
    if lo is not None and hi is not None:
        check.measured = (f"{y[k_lo] / scale:.4g} to {y[k_hi] / scale:.4g}{u}, worst at "
                          f"{ts[k]:.3f} s")  # fmt: skip
    else:
        check.measured = f"{'max' if k == k_hi else 'min'} {y[k] / scale:.4g}{u} at {ts[k]:.3f} s"
    return check


def _emergency(sc: Scenario, trace: dict[str, np.ndarray]) -> list[CheckResult]:
    ex, out = sc.expect, []
    entered = emergency_entry(trace)
    seen = "never" if entered is None else f"at {entered:.3f} s"
    em = ex.emergency
    if em is not None:
        req = em.id or ex.ids.get("emergency")
        check = CheckResult("emergency", "never", seen, [], req, "egs/emergency", t=entered)
        out.append(check)
        if em.never and entered is not None:
            check.failures.append(f"emergency program entered at {entered:.3f} s, expected never")
        elif not em.never:
            hi = em.after + em.within
            check.window = (em.after, hi)
            code = "" if em.fault_code is None else f", fault code {em.fault_code}"
            check.expected = f"entered in [{em.after:g}, {hi:g}] s{code}"
            if entered is None or not em.after <= entered <= hi:
                check.failures.append(
                    f"emergency program expected in [{em.after:g}, {hi:g}] s, entered {seen}"
                )
            elif em.fault_code is not None:
                t = trace["t"]
                k = min(int(np.searchsorted(t, entered)) + 2, len(t) - 1)
                got = int(trace["egs/fault"][k])
                check.measured += f", fault code {got}"
                if got != em.fault_code:
                    check.failures.append(
                        f"emergency with fault code {got}, expected {em.fault_code}"
                    )
    if ex.no_shift_in_emergency:
        check = CheckResult("no shift in emergency", "no shift commanded, the gear held",
                            "not entered", [], ex.ids.get("no_shift_in_emergency"))  # fmt: skip
        out.append(check)
    if ex.no_shift_in_emergency and entered is not None:
        check.window = (entered, float(trace["t"][-1]))
        t = trace["t"]
        after = t > entered + 0.02
        targets = trace["egs/gear_target"][after]
        if len(targets) and np.any(targets != targets[0]):
            k = int(np.argmax(targets != targets[0]))
            check.t = float(t[after][k])
            check.failures.append(
                f"the EGS commanded a shift at {t[after][k]:.2f} s in the emergency program"
            )
        settled = t > entered + settings()["emergency"]["settle_s"]
        gears = gear_names(trace["gear/actual"][settled])
        changed = [i for i in range(1, len(gears)) if gears[i] != gears[0]]
        if changed:
            when = float(t[settled][changed[0]])
            check.t = when if check.t is None else check.t
            check.failures.append(
                f"the gearbox left {gears[0]} at {when:.2f} s in the emergency program"
            )
        check.measured = "; ".join(check.failures) or "none"
    return out
