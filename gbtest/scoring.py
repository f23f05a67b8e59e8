"""Verdicts: a scenario's expectations checked against its trace and events."""

from __future__ import annotations

import numpy as np

from gbtest.errors import InputError
from gbtest.mechanics.network import Network
from gbtest.scenario import Scenario

Event = tuple[float, str, str, str]  # t, element, old mode, new mode (one definition)


def check_expectations(
    sc: Scenario,
    trace: dict[str, np.ndarray],
    gear_sequence: list[str],
    events: list[Event],
    net: Network,
) -> list[str]:
    """Failures, one sentence each; an empty list is a pass."""
    failures: list[str] = []
    ex = sc.expect
    if ex.gear_sequence is not None and gear_sequence != ex.gear_sequence:
        failures.append(f"gear sequence {gear_sequence}, expected {ex.gear_sequence}")
    for i, ev in enumerate(ex.events):
        try:
            name = net.element(ev.element).name
        except KeyError:
            names = {e.name for e in net.friction} | {e.freewheel for e in net.friction}
            known = ", ".join(sorted(n for n in names if n))
            raise InputError(
                sc.file,
                f"expect.event[{i}].element",
                f"unknown element {ev.element!r}; expected one of {known}",
            ) from None
        hits = [t for t, el, _, new in events if el == name and new == ev.to]
        if not any(ev.after <= t <= ev.before for t in hits):
            seen = ", ".join(f"{t:.3f} s" for t in hits) or "never"
            failures.append(
                f"{ev.element} -> {ev.to} expected in [{ev.after:g}, {ev.before:g}] s, seen {seen}"
            )
    t = trace["t"]
    for i, lim in enumerate(ex.limits):
        if lim.signal not in trace:
            raise InputError(
                sc.file,
                f"expect.limit[{i}].signal",
                f"unknown signal {lim.signal!r}; expected one of {', '.join(sorted(trace))}",
            )
        sel = (t >= lim.after) & (t <= lim.before)
        y = trace[lim.signal][sel]
        window = f"[{lim.after:g}, {lim.before:g}] s"
        if y.size == 0:
            failures.append(f"{lim.signal}: no samples in {window}")
            continue
        if np.isnan(y).any():
            failures.append(f"{lim.signal} is not a number in {window} (the run diverged?)")
            continue
        if lim.max is not None and float(y.max()) > lim.max:
            k = int(np.argmax(y))
            failures.append(
                f"{lim.signal} = {y[k]:.4g} at {t[sel][k]:.3f} s exceeds max {lim.max:g}"
            )
        if lim.min is not None and float(y.min()) < lim.min:
            k = int(np.argmin(y))
            failures.append(
                f"{lim.signal} = {y[k]:.4g} at {t[sel][k]:.3f} s is below min {lim.min:g}"
            )
    return failures
