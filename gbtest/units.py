"""Unit conversions at the edges (parameter files, reports, CLI); SI inside."""

import math

RPM = 2.0 * math.pi / 60.0  # rad/s per rpm
BAR = 1e5  # Pa per bar
KMH = 1.0 / 3.6  # m/s per km/h
G = 9.80665  # m/s², standard gravity

# The SI unit of a trace signal, by its name (the first match: whole name, then its prefix)
SIGNAL_UNITS = {"T/oil": "°C", "p/": "Pa", "w/": "rad/s", "v/": "m/s", "a/": "m/s²", "x/": "m",
                "tau/": "N·m", "T/": "N·m", "V/": "m³"}  # fmt: skip


def signal_unit(signal: str) -> str:
    """The SI unit of a signal's values ("" for those without one: gears, modes, flags)."""
    if signal in SIGNAL_UNITS:
        return SIGNAL_UNITS[signal]
    return next(
        (u for k, u in SIGNAL_UNITS.items() if k.endswith("/") and signal.startswith(k)), ""
    )
