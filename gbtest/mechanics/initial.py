"""A rolling start: the drivetrain at a road speed in a gear, as if it had been driving.

Kinematics: the speeds solve the network's kinematic rows (planetary sets, gears, joined
shafts) with

    w_b - w_a = 0      for every element the gear engages (the gearbox's shift table),
    w_b - w_a = 0      across every driveline compliance (no relative speed),
    w_body    = ±v/r   (backwards in R; the driven wheels' tyres roll without slip),
    w_turbine = w_impeller    (the converter without slip, lock-up open),

unless the converter row would hold the engine below idle (low speed in a high gear, or
neutral): then the engine idles and the turbine turns as the gear makes it.

Torques (in gear): the engine speed is then moved to where the engine's torque at the pedal
of t = 0, less the load on it (the pump), equals what the converter takes at that slip
(brentq on the engine's acceleration), and every compliance is wound up to the torque it
carries when the whole drivetrain accelerates as one body: its multiplier as a rigid
constraint, so phi_b - phi_a = phi_rel0 + tau/c. The run then starts in steady slip, with no
torque to build up and no shuffle to ring out.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

import numpy as np
import scipy

from gbtest.mechanics.converter import TorqueConverter
from gbtest.mechanics.engine import Engine
from gbtest.mechanics.friction import BACKWARD, FORWARD, FREE, STUCK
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
    phi: Vector  # rad, every shaft: the compliances wound up to their torque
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


@dataclass
class _Balance:
    a: Vector  # rad/s², every shaft
    springs: Vector  # N·m each compliance carries (its multiplier as a rigid row)
    stuck: dict[int, float]  # N·m, the multiplier of every stuck element (MSL sign)


def _balance(
    net: Network, w: Vector, stuck: tuple[int, ...], engine: Engine, load_nm: float
) -> _Balance:
    """Accelerations and torques at t = 0 with the given elements and every compliance rigid
    (the other elements slide, or are free without normal force)."""
    n = net.n
    springs = [ld for ld in net.loads if isinstance(ld, SpringDamper)]
    modes, free = [], []
    for k, e in enumerate(net.friction):
        w_rel = e.w_rel(w.tolist())
        open_ = k not in stuck and e.fn(0.0) <= 0.0
        md = FORWARD if w_rel > 0.0 else (BACKWARD if w_rel < 0.0 and not e.one_way else STUCK)
        modes.append(STUCK if k in stuck else FREE if open_ else md)
        free.append(open_)
    F, _, _ = net.forces(0.0, w, np.zeros(n), modes, free)
    F[engine.shaft] -= load_nm
    held = net.stuck_of(modes)
    rows = net.rows(held)
    rigid = [net.constraint_row({ld.b: 1.0, ld.a: -1.0}) for ld in springs]
    G = np.vstack([rows, *rigid]) if rigid else rows
    m = G.shape[0]
    K = net.saddle(G)
    sol = np.linalg.lstsq(K, np.concatenate([F, np.zeros(m)]), rcond=None)[0]
    nc = len(net.constraints)
    if net.lossy:  # the meshes' losses at the lossless multipliers, as the simulators take them
        net.add_mesh_losses(w, sol[n : n + nc], F)  # (the powers: not needed here)
        sol = np.linalg.lstsq(K, np.concatenate([F, np.zeros(m)]), rcond=None)[0]
    lam = {k: float(sol[n + nc + j]) for j, k in enumerate(held)}
    return _Balance(sol[:n], sol[n + m - len(rigid) : n + m], lam)


def _engine_in_slip(
    net: Network, w: Vector, stuck: tuple[int, ...], engine: Engine, load_nm: float
) -> Vector:
    """The speeds with the engine where its acceleration is 0: its torque at the pedal of
    t = 0, less the load, is what the converter takes at that slip."""
    e = engine.shaft

    def accel(w_e: float) -> float:
        v = w.copy()
        v[e] = w_e
        return float(_balance(net, v, stuck, engine, load_nm).a[e])

    lo, hi = max(engine.w_stall, 0.5 * engine.w_idle), engine.full_load.x[-1]
    pedal = 100.0 * engine.pedal.value(0.0)
    if accel(hi) >= 0.0:
        raise ValueError(
            f"at {pedal:g} % pedal the engine would run past the {hi / RPM:.0f} rpm of its "
            "full-load curve before the converter takes its torque: start faster or in a "
            "lower gear"
        )
    if accel(lo) <= 0.0:
        raise ValueError(
            f"at {pedal:g} % pedal the converter takes more than the engine gives even at "
            f"{lo / RPM:.0f} rpm: the engine would stall"
        )
    w = w.copy()
    w[e] = scipy.optimize.brentq(accel, lo, hi, xtol=1e-9)
    return w


def _wound(net: Network, bal: _Balance) -> Vector:
    """Angles that wind every compliance to the torque it carries: tau = c·(phi_b - phi_a -
    phi_rel0), the spring acting +tau on a and -tau on b as a rigid row's multiplier does."""
    phi = np.zeros(net.n)
    springs = [ld for ld in net.loads if isinstance(ld, SpringDamper)]
    for ld, tau in zip(springs, bal.springs, strict=True):
        phi[ld.b] = (phi[ld.a] if ld.a >= 0 else 0.0) + ld.phi_rel0 + float(tau) / ld.c
    return phi


def lockup_clutches(net: Network) -> set[int]:
    """The friction elements that bridge the torque converter (impeller to turbine)."""
    conv = _one(net, TorqueConverter, "torque converter")
    assert isinstance(conv, TorqueConverter)
    pair = {conv.impeller, conv.turbine}
    return {k for k, e in enumerate(net.friction) if {e.a, e.b} == pair}


def rolling_start(
    net: Network,
    state: InitialState,
    engine_load_nm: float = 0.0,
    lockup: bool = False,
    applied: Collection[int] | None = None,
) -> RollingStart:
    """The shaft speeds and angles of the state. ``engine_load_nm``: what else loads the
    engine (the gearbox pump), N·m; ``lockup``: the converter's lock-up clutch closed;
    ``applied``: the elements known to have a normal force (once the hydraulics settled),
    so that a freewheel that would overrun, with no brake beside it, is found. ValueError
    (one sentence) if the network or the state does not allow it (no such gear, the engine
    would over-rev or stall, a freewheel would overrun, speeds undetermined)."""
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
    engaged = {net.element_index(e) for e in gear.elements}
    rolling = {k for k, e in enumerate(net.friction) if e.rolls}  # tyres: no wheel spin
    locked = lockup_clutches(net) if lockup else set()
    stuck = tuple(sorted(engaged | locked | rolling))
    rows = [net.constraint_row(c.coefs) for c in net.constraints]
    rows += [net.friction_row(net.friction[k]) for k in sorted(engaged | rolling)]
    rows += [
        net.constraint_row({ld.b: 1.0, ld.a: -1.0})
        for ld in net.loads
        if isinstance(ld, SpringDamper)
    ]
    coupled = net.constraint_row({conv.turbine: 1.0, conv.impeller: -1.0})
    sign = -1.0 if state.gear == "R" else 1.0
    pins = {road.shaft: sign * state.speed_mps / road.radius}
    w = None if gear.neutral else _solve(net, [*rows, coupled], pins)
    if w is None or (w[engine.shaft] < engine.w_idle and not lockup):
        # neutral: the turbine runs with the idling engine; in gear: the converter slips
        extra = [coupled] if gear.neutral or lockup else []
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
    if not gear.neutral and not lockup:
        w = _engine_in_slip(net, w, stuck, engine, engine_load_nm)
    bal = _balance(net, w, stuck, engine, engine_load_nm)
    pressed = set(applied or ())
    for name in gear.elements if applied is not None else ():
        k = net.element_index(name)
        e = net.friction[k]
        # a freewheel carries torque one way only: its multiplier > 0 means it overruns,
        # unless the brake beside it is applied
        if name == e.freewheel and bal.stuck[k] > 0.0 and k not in pressed:
            pedal = 100.0 * engine.pedal.value(0.0)
            raise ValueError(
                f"at {pedal:g} % pedal the freewheel {e.freewheel} of gear {state.gear} would "
                "overrun (the car coasts): start with the pedal pressed or in another gear"
            )
    return RollingStart(w, _wound(net, bal), stuck, float(w[engine.shaft]) / RPM)
