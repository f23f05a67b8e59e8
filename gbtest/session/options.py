"""The command line's choices, checked before anything runs, in one message style: the
option, what it expects and, for a number, what it got (``--p-tol: expected a pressure
>= 0 bar, got -1``). Each refusal is a ``GbtestError`` (exit code 2: bad usage)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from gbtest.can.bus import BusSpec, bus_from_config, parse_bus
from gbtest.errors import GbtestError


def one_of(option: str, value: str | None, allowed: Sequence[str]) -> None:
    """``value`` (None: not given) must be one of ``allowed``."""
    if value is not None and value not in allowed:
        choices = ", ".join(allowed[:-1]) + f" or {allowed[-1]}" if len(allowed) > 1 else allowed[0]
        raise GbtestError(f"{option}: expected {choices}")


def check_tolerances(p_tol_bar: float, time_tol_s: float, *, zero_time: bool = True) -> None:
    """The tube of ``--p-tol`` and ``--time-tol`` (run, diff, compare): a pressure >= 0 bar
    and a time >= 0 s, or > 0 s where the time tolerance is also the grid step of the
    comparison (``zero_time=False``: compare). NaN is no tolerance."""
    if not p_tol_bar >= 0.0:
        raise GbtestError(f"--p-tol: expected a pressure >= 0 bar, got {p_tol_bar:g}")
    if not (time_tol_s >= 0.0 if zero_time else time_tol_s > 0.0):
        bound = ">=" if zero_time else ">"
        raise GbtestError(f"--time-tol: expected a time {bound} 0 s, got {time_tol_s:g}")


def bus_choice(bus: str | None, bitrate: int | None, config: Path | None) -> BusSpec | None:
    """The bus of ``--bus INTERFACE:CHANNEL`` (which wins), else of ``--config``'s [bus]
    table, else None (the scenario's or the default)."""
    if bus:
        return parse_bus(bus, bitrate)
    if config is not None:
        return bus_from_config(str(config))
    return None
