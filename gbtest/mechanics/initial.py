"""A rolling start: the drivetrain at a road speed in a gear, kinematically consistent.

The speeds solve the network's kinematic rows (planetary sets, gears, joined shafts) with

    w_b - w_a = 0      for every element the gear engages (the gearbox's shift table),
    w_b - w_a = 0      across every driveline compliance (spring-dampers unwound),
    w_wheels  = ±v/r   (backwards in R),
    w_turbine = w_impeller    (the converter without slip, lock-up open),

unless the converter row would hold the engine below idle (low speed in a high gear, or
neutral): then the engine idles and the turbine turns as the gear makes it. Nothing is wound
up and the converter passes no torque at t = 0; the engine and the road load build the
driveline torques in the first tenths of a second, as after a rolling power-on of a bench.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gbtest.mechanics.converter import TorqueConverter
from gbtest.mechanics.engine import Engine
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.loads import SpringDamper
from gbtest.mechanics.network import Network, Vector
from gbtest.mechanics.vehicle import RoadLoad
from gbtest.units import RPM


@dataclass(frozen=True)
class InitialState:
    """Where a run starts: road speed (m/s, ≥ 0) and the gear of the shift table engaged."""

    speed_mps: float = 0.0
    gear: str = "N"


@dataclass
class RollingStart:
    w: Vector  # rad/s, every shaft
    stuck: tuple[int, ...]  # friction elements engaged by the gear (indices)
    engine_rpm: float


def _one(net: Network, kind: type, what: str) -> object:
    found = [ld for ld in net.loads if isinstance(ld, kind)]
    if len(found) != 1:
        raise ValueError(f"a rolling start needs one {what} in the network, it has {len(found)}")
    return found[0]


def _solve(net: Network, rows: list[Vector], pins: dict[int, float]) -> Vector | None:
    """The speeds that satisfy the rows and the pinned speeds; None if some are undetermined."""
    n = net.n
    A = list(rows)
    b = [0.0] * len(rows)
    for i, v in pins.items():
        e = np.zeros(n)
        e[i] = 1.0
        A.append(e)
        b.append(v)
    M = np.array(A, dtype=float).reshape(len(A), n)
    if np.linalg.matrix_rank(M) < n:
        return None
    w, *_ = np.linalg.lstsq(M, np.array(b), rcond=None)
    return np.asarray(w, dtype=float)


def rolling_start(net: Network, state: InitialState) -> RollingStart:
    """The shaft speeds of the state; ValueError (one sentence) if the network or the state
    does not allow it (no such gear, the engine would over-rev, speeds left undetermined)."""
    gb = gearbox_of(net)
    if state.gear not in gb.gears:
        raise ValueError(f"expected a gear of the shift table: {', '.join(gb.gears)}")
    if not state.speed_mps >= 0.0:
        raise ValueError("expected a speed of at least 0")
    road = _one(net, RoadLoad, "vehicle")
    engine = _one(net, Engine, "engine")
    conv = _one(net, TorqueConverter, "torque converter")
    assert isinstance(road, RoadLoad) and isinstance(engine, Engine)
    assert isinstance(conv, TorqueConverter)
    gear = gb.gears[state.gear]
    stuck = tuple(sorted({net.element_index(e) for e in gear.elements}))
    rows = [net.constraint_row(c.coefs) for c in net.constraints]
    rows += [net.friction_row(net.friction[k]) for k in stuck]
    rows += [
        net.constraint_row({ld.b: 1.0, ld.a: -1.0})
        for ld in net.loads
        if isinstance(ld, SpringDamper)
    ]
    coupled = net.constraint_row({conv.turbine: 1.0, conv.impeller: -1.0})
    sign = -1.0 if state.gear == "R" else 1.0
    pins = {road.shaft: sign * state.speed_mps / road.radius}
    w = None if gear.neutral else _solve(net, [*rows, coupled], pins)
    if w is None or w[engine.shaft] < engine.w_idle:
        # neutral: the turbine runs with the idling engine; in gear: the converter slips
        extra = [coupled] if gear.neutral else []
        w = _solve(net, [*rows, *extra], {**pins, engine.shaft: engine.w_idle})
    if w is None:
        raise ValueError(f"gear {state.gear} leaves shaft speeds undetermined at a rolling start")
    w_max = engine.full_load.x[-1]
    rpm = float(w[engine.shaft]) / RPM
    if w[engine.shaft] > w_max:
        raise ValueError(
            f"{3.6 * state.speed_mps:g} km/h in gear {state.gear} turns the engine at "
            f"{rpm:.0f} rpm, above the {w_max / RPM:.0f} rpm of its full-load curve"
        )
    return RollingStart(w, stuck, rpm)
