"""Plant faults: the kinds of fault inside the plant, what each acts on, the values it takes
and the targets it has in a plant of a given circuit (one set of rules for every formulation)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from gbtest.hydraulics.circuit import Circuit
from gbtest.mechanics.friction import FORWARD, STUCK, W_ZERO, FrictionElement
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.network import Network


# -- plant faults ---------------------------------------------------------------------------
@dataclass(frozen=True)
class PlantFaultKind:
    """A kind of fault inside the plant: what it acts on and the value that means no fault."""

    target: str  # "eds" | "mv" | "cylinder" | "pump" | "element" | "freewheel"
    neutral: float
    unit: str  # for messages
    doc: str


PLANT_FAULTS: dict[str, PlantFaultKind] = {
    "eds_lag": PlantFaultKind(
        "eds", 1.0, "factor", "factor on the EDS's first-order lag time constant tau"
    ),
    "eds_stuck": PlantFaultKind(
        "eds",
        math.nan,
        "Pa",
        "output pressure at which the EDS spool sticks, still limited by its supply; NaN: free",
    ),
    "mv_stuck": PlantFaultKind(
        "mv",
        math.nan,
        "position 0..1",
        "shift-valve spool position at which it sticks whatever its solenoid; NaN: free",
    ),
    "leak": PlantFaultKind(
        "cylinder", 0.0, "m³/(s·Pa)", "extra seal leakage to the sump, added to the nominal one"
    ),
    "pump_delivery": PlantFaultKind(
        "pump", 1.0, "factor", "factor on the pump's delivered flow (wear, low oil level, air)"
    ),
    "mu_factor": PlantFaultKind(
        "element", 1.0, "factor", "factor on the friction coefficient, sliding and static"
    ),
    "freewheel_failed": PlantFaultKind(
        "freewheel", 0.0, "0/1", "1: the freewheel no longer locks; its brake still works"
    ),
}

# The values each kind accepts (NaN besides, where NaN is its neutral value).
_FAULT_VALUES: dict[str, tuple[Callable[[float], bool], str]] = {
    "eds_lag": (lambda v: v > 0.0, "a factor > 0"),
    "eds_stuck": (lambda v: v >= 0.0, "a pressure >= 0 Pa or NaN (free)"),
    "mv_stuck": (lambda v: 0.0 <= v <= 1.0, "a position in [0, 1] or NaN (free)"),
    "leak": (lambda v: v >= 0.0, "an extra leakage >= 0 m³/(s·Pa)"),
    "pump_delivery": (lambda v: v >= 0.0, "a factor >= 0"),
    "mu_factor": (lambda v: v >= 0.0, "a factor >= 0"),
    "freewheel_failed": (lambda v: v in (0.0, 1.0), "0 (works) or 1 (failed)"),
}

FaultSchedule = Sequence[tuple[float, str, str, float]]  # (t s, kind, target, value)


def plant_fault_targets(circuit: Circuit, kind: str, net: Network | None = None) -> list[str]:
    """The names a plant fault of this kind can act on in a plant of this circuit (the
    drivetrain network is loaded from the circuit unless given)."""
    if kind not in PLANT_FAULTS:
        raise ValueError(f"unknown plant fault {kind!r}; expected one of {', '.join(PLANT_FAULTS)}")
    what = PLANT_FAULTS[kind].target
    if what == "eds":
        return [e.name for e in circuit.eds]
    if what == "mv":
        return list(circuit.routing.mvs)
    if what == "cylinder":
        return [c.name for c in circuit.cylinders]
    if what == "pump":
        return [pump.name for pump in circuit.pumps]
    if what == "element":
        return [c.element for c in circuit.cylinders]  # the hydraulically applied ones
    net = net if net is not None else load_network(circuit.mechanics)
    # by kind, not one_way: a failed freewheel is still there to be repaired
    return [e.freewheel for e in net.friction if e.kind == "one_way_clutch" and e.freewheel]


def is_neutral(kind: str, value: float) -> bool:
    neutral = PLANT_FAULTS[kind].neutral
    return math.isnan(value) if math.isnan(neutral) else value == neutral


def set_element_fault(e: FrictionElement, kind: str, value: float) -> None:
    if kind == "mu_factor":
        e.mu_factor = value
    else:
        e.freewheel_failed = value == 1.0


def relock_mode(e: FrictionElement, w: np.ndarray) -> int:
    """The mode of a freewheel that locks again: overrunning, or locked (blocking any
    backward slip, as at the start of a run)."""
    return FORWARD if e.w_rel(w.tolist()) > W_ZERO else STUCK
