"""Plant faults: the kinds of fault inside the plant, the component field each one sets, the
values it takes and the components it can act on in a plant of a given circuit (one set of
rules for every formulation and for the scenario's ``[[fault]]`` entries).

A plant fault is state on a component: an EDS's lag factor or stuck pressure, a shift valve's
stuck position, a cylinder's extra leakage, a pump's delivered share, a friction element's
mu factor or its freewheel's failure. Setting one sets that field; each formulation then
re-reads the component that changed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from gbtest.hydraulics.circuit import Circuit, Cylinder, Eds, Mv, Pump
from gbtest.mechanics.friction import FORWARD, STUCK, W_ZERO, FrictionElement
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.network import Network

Component = Eds | Mv | Cylinder | Pump | FrictionElement


# -- plant faults ---------------------------------------------------------------------------
@dataclass(frozen=True)
class PlantFaultKind:
    """A kind of fault inside the plant: the component it acts on, the field of that
    component it sets, the value that means no fault and the values it accepts."""

    target: str  # "eds" | "mv" | "cylinder" | "pump" | "element" | "freewheel"
    field: str
    neutral: float
    unit: str  # for messages
    doc: str
    accepts: Callable[[float], bool]
    expected: str  # the accepted values, for messages
    state: Callable[[float], float | bool] = float  # the field's value from the fault's


PLANT_FAULTS: dict[str, PlantFaultKind] = {
    "eds_lag": PlantFaultKind(
        "eds",
        "lag_factor",
        1.0,
        "factor",
        "factor on the EDS's first-order lag time constant tau",
        lambda v: v > 0.0,
        "a factor > 0",
    ),
    "eds_stuck": PlantFaultKind(
        "eds",
        "stuck",
        math.nan,
        "Pa",
        "output pressure at which the EDS spool sticks, still limited by its supply; NaN: free",
        lambda v: v >= 0.0,
        "a pressure >= 0 Pa or NaN (free)",
    ),
    "eds_offset": PlantFaultKind(
        "eds",
        "current_offset",
        0.0,
        "A",
        "shift of the EDS's characteristic along the current: it gives the pressure of the "
        "current that much lower (a weakened or stiffened spool spring, a drifted magnet)",
        math.isfinite,
        "a current offset in A",
    ),
    "mv_stuck": PlantFaultKind(
        "mv",
        "stuck",
        math.nan,
        "position 0..1",
        "shift-valve spool position at which it sticks whatever its solenoid; NaN: free",
        lambda v: 0.0 <= v <= 1.0,
        "a position in [0, 1] or NaN (free)",
    ),
    "leak": PlantFaultKind(
        "cylinder",
        "extra_leakage",
        0.0,
        "m³/(s·Pa)",
        "extra seal leakage to the sump, added to the nominal one",
        lambda v: v >= 0.0,
        "an extra leakage >= 0 m³/(s·Pa)",
    ),
    "pump_delivery": PlantFaultKind(
        "pump",
        "delivery",
        1.0,
        "factor",
        "factor on the pump's delivered flow (wear, low oil level, air)",
        lambda v: v >= 0.0,
        "a factor >= 0",
    ),
    "mu_factor": PlantFaultKind(
        "element",
        "mu_factor",
        1.0,
        "factor",
        "factor on the friction coefficient, sliding and static",
        lambda v: v >= 0.0,
        "a factor >= 0",
    ),
    "freewheel_failed": PlantFaultKind(
        "freewheel",
        "freewheel_failed",
        0.0,
        "0/1",
        "1: the freewheel no longer locks; its brake still works",
        lambda v: v in (0.0, 1.0),
        "0 (works) or 1 (failed)",
        lambda v: v == 1.0,
    ),
}

# The values each kind accepts (NaN besides, where NaN is its neutral value).
_FAULT_VALUES: dict[str, tuple[Callable[[float], bool], str]] = {
    kind: (spec.accepts, spec.expected) for kind, spec in PLANT_FAULTS.items()
}

FaultSchedule = Sequence[tuple[float, str, str, float]]  # (t s, kind, target, value)

TARGETS = ("eds", "mv", "cylinder", "pump", "element", "freewheel")

# The components a fault acting on each target can set, by name.
_OF_CIRCUIT: dict[str, Callable[[Circuit], dict[str, Component]]] = {
    "eds": lambda c: {e.name: e for e in c.eds},
    "mv": lambda c: {m.name: m for name in c.routing.mvs for m in c.mvs if m.name == name},
    "cylinder": lambda c: {cyl.name: cyl for cyl in c.cylinders},
    "pump": lambda c: {p.name: p for p in c.pumps},
}


def _freewheels(net: Network) -> dict[str, Component]:
    # by kind, not one_way: a failed freewheel is still there to be repaired
    return {e.freewheel: e for e in net.friction if e.kind == "one_way_clutch" and e.freewheel}


def components(circuit: Circuit, what: str, net: Network) -> dict[str, Component]:
    """The components of this plant that a fault acting on ``what`` can set, by name."""
    if what == "freewheel":
        return _freewheels(net)
    if what == "element":  # the hydraulically applied ones
        return {c.element: net.element(c.element) for c in circuit.cylinders}
    return _OF_CIRCUIT[what](circuit)


def target_names(circuit: Circuit, what: str, net: Network | None = None) -> list[str]:
    """The names a fault acting on ``what`` (one of TARGETS) can target in a plant of this
    circuit. The freewheels come from the drivetrain network, loaded from the circuit unless
    given (``load_network`` keeps it by content)."""
    if what not in TARGETS:
        raise ValueError(f"unknown target {what!r}; expected one of {', '.join(TARGETS)}")
    if what == "freewheel":
        return list(_freewheels(load_network(circuit.mechanics) if net is None else net))
    if what == "element":
        return [c.element for c in circuit.cylinders]
    return list(_OF_CIRCUIT[what](circuit))


def plant_fault_targets(circuit: Circuit, kind: str, net: Network | None = None) -> list[str]:
    """The names a plant fault of this kind can act on in a plant of this circuit (the
    drivetrain network is loaded from the circuit unless given)."""
    if kind not in PLANT_FAULTS:
        raise ValueError(f"unknown plant fault {kind!r}; expected one of {', '.join(PLANT_FAULTS)}")
    return target_names(circuit, PLANT_FAULTS[kind].target, net)


def is_neutral(kind: str, value: float) -> bool:
    neutral = PLANT_FAULTS[kind].neutral
    return math.isnan(value) if math.isnan(neutral) else value == neutral


def set_fault_state(
    circuit: Circuit, net: Network, kind: str, target: str, value: float
) -> tuple[Component, bool]:
    """Set the (checked) fault's field on its component. Returns the component, for the
    formulation to re-read, and whether it is a freewheel that locks again (the formulation
    then picks its mode, ``relock_mode``)."""
    spec = PLANT_FAULTS[kind]
    comp = components(circuit, spec.target, net)[target]
    locked = _locks(comp)
    setattr(comp, spec.field, spec.state(value))
    return comp, _locks(comp) and not locked


def _locks(comp: Component) -> bool:
    return isinstance(comp, FrictionElement) and comp.one_way


def relock_mode(e: FrictionElement, w: np.ndarray) -> int:
    """The mode of a freewheel that locks again: overrunning, or locked (blocking any
    backward slip, as at the start of a run)."""
    return FORWARD if e.w_rel(w.tolist()) > W_ZERO else STUCK
