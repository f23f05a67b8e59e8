"""The Plant contract and its two formulations: acausal reference and causal real-time model.

Both are built from the same circuit file (which names its drivetrain network) and take the
same inputs, as signals of time:

    i/EDS1..i/EDS5   EDS currents, A            mv/MV1..mv/MV3   shift solenoids, 0/1
    selector         lever P/R/N/D (codes 0-3)  pedal            accelerator, 0..1
    brake            service brake, 0..1        road/grade       rise/run
    T/request        engine torque limit from the controller, N·m

and give the same named outputs (SI): ``p/<cylinder>``, ``p/line``, ``p/<node>``,
``x/<cylinder>``, ``w/<shaft>``, ``mode/<element>``, ``tau/<element>``, ``T/out`` (gearbox
output torque), ``a/vehicle``, ``v/vehicle``, ``gear/actual``, and the inputs themselves.

Plant faults (``PLANT_FAULTS``) act the same way on both: ``set_fault(kind, target, value)``
switches one from the plant's current time on (its neutral value clears it), and
``run_faulted`` runs open loop with faults switched at given times.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gbtest.errors import InputError, SimulationError
from gbtest.hydraulics.acausal import AcausalHydraulics, NormalForce
from gbtest.hydraulics.actuation import SELECTOR_CODE, Actuation
from gbtest.hydraulics.circuit import Circuit, check_against, load_circuit
from gbtest.mechanics.friction import FORWARD, STUCK, W_ZERO, FrictionElement
from gbtest.mechanics.gearbox import Gearbox, gearbox_of
from gbtest.mechanics.initial import InitialState, RollingStart, lockup_clutches, rolling_start
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.network import Network
from gbtest.mechanics.simulate import Simulator
from gbtest.mechanics.vehicle import RoadLoad
from gbtest.mechanics.vehicle import overrides as vehicle_overrides
from gbtest.signals import Constant, Held, InputRef, Signal

Trace = dict[str, np.ndarray]
MODELS = ("causal", "acausal")
NO_GEAR = np.nan
# s a rolling start lets the hydraulics settle with the drivetrain held: several fill times of
# the largest cylinder and EDS lags, so that every engaged element starts at its pressure
SETTLE_S = 1.0

DEFAULT_INPUTS: dict[str, float] = {
    "pedal": 0.0,
    "brake": 0.0,
    "road/grade": 0.0,
    "T/request": 1e9,
    "selector": SELECTOR_CODE["N"],
}


def gear_numbers(modes: np.ndarray, net: Network, gb: Gearbox) -> np.ndarray:
    """gear/actual per sample: the gear whose elements are all stuck (R = -1, N = 0, NaN while
    shifting)."""
    stuck = modes == STUCK
    order = sorted(
        gb.gears.values(), key=lambda g: (g.neutral, -len(g.elements))
    )  # driving gears first, the ones with more elements first
    out = np.full(len(modes), NO_GEAR)
    for g in reversed(order):
        cols = [net.element_index(e) for e in g.elements]
        hit = np.all(stuck[:, cols], axis=1)
        code = -1.0 if g.name == "R" else 0.0 if g.neutral else float(g.name)  # names checked
        out[hit] = code
    return out


def plant_inputs(circuit: Circuit) -> set[str]:
    """The names of every input of a plant built on this circuit."""
    known = set(DEFAULT_INPUTS) | {f"i/{e.name}" for e in circuit.eds}
    return known | {f"mv/{m.name}" for m in circuit.mvs}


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


def _set_element_fault(e: FrictionElement, kind: str, value: float) -> None:
    if kind == "mu_factor":
        e.mu_factor = value
    else:
        e.freewheel_failed = value == 1.0


def _relock_mode(e: FrictionElement, w: np.ndarray) -> int:
    """The mode of a freewheel that locks again: overrunning, or locked (blocking any
    backward slip, as at the start of a run)."""
    return FORWARD if e.w_rel(w.tolist()) > W_ZERO else STUCK


class Plant(ABC):
    """Gearbox hydraulics and drivetrain, driven by actuator and driver inputs."""

    model = ""
    net: Network

    def __init__(
        self, circuit: str | Path, inputs: Mapping[str, Signal], source: str = "<inputs>"
    ) -> None:
        self.circuit: Circuit = load_circuit(circuit)
        self.source = source
        known = plant_inputs(self.circuit)
        for name in inputs:
            if name not in known:
                raise InputError(
                    source,
                    f"inputs.{name}",
                    f"unknown plant input; expected {', '.join(sorted(known))}",
                )
        self.signals: dict[str, Signal] = {k: Constant(v) for k, v in DEFAULT_INPUTS.items()}
        self.signals.update(inputs)
        self.stats: dict[str, Any] = {}
        self.faults: dict[tuple[str, str], float] = {}  # active: (kind, target) -> value
        self._rolling: RollingStart | None = None
        self._state = InitialState()

    def run(self, t_end: float, dt_out: float = 1e-3) -> Trace:
        """Simulate from t = 0 to t_end (s); outputs every dt_out."""
        return self._run_schedule(t_end, [], dt_out)

    @property
    @abstractmethod
    def time(self) -> float:
        """The plant's current time, s."""

    # -- a rolling start ---------------------------------------------------------------------
    def start(self, state: InitialState) -> None:
        """Start at this state instead of at rest (before the first step): the speeds of the
        rolling start (``gbtest.mechanics.initial``) and the gear's elements engaged; then
        ``settle`` the hydraulics. Raises ValueError (one sentence) for a state the
        drivetrain cannot take."""
        if self.time != 0.0:
            raise ValueError(f"a plant starts at t = 0, not at {self.time:g} s")
        self._rolling = rolling_start(self.net, state)
        self._state = state
        self._start(self._rolling)

    def settle(self, values: Mapping[str, float] | None = None) -> StartCheck:
        """After ``start``: the hydraulics settled with the drivetrain held, under the inputs
        at t = 0 (in a closed loop: the controller's first commands, ``values``, held from
        t = 0); then the engine's slip again with the pump's load, and the lock-up clutch
        closed if those inputs apply it. Says which elements of the gear the inputs leave
        open and which others they apply (a shift under way, a tie-up). Raises ValueError
        (one sentence) for a state the drivetrain cannot take with those elements."""
        if self._rolling is None or self.time != 0.0:
            raise ValueError("a plant settles after start(), before its first step")
        self._settle(self._rolling, dict(values or {}))
        net, gear = self.net, gearbox_of(self.net).gears[self._state.gear]
        applied = {
            net.element_index(cyl.element)
            for c, cyl in enumerate(self.circuit.cylinders)
            if cyl.pack_force(self._piston(c))[0] > 0.0
        }
        engaged = {net.element_index(name) for name in gear.elements}
        lockups = lockup_clutches(net)
        check = StartCheck(
            # a freewheel locks by itself
            [n for n in gear.elements if net.element(n).freewheel != n
             and net.element_index(n) not in applied],
            [net.friction[k].name for k in sorted(applied - engaged - lockups)],
        )  # fmt: skip
        # the settled line pressure loads the engine through the pump: its slip again
        self._rolling = rolling_start(
            net, self._state, self._pump_torque(), bool(applied & lockups), applied
        )
        self._start(self._rolling)
        return check

    @abstractmethod
    def _start(self, rs: RollingStart) -> None:
        """Take the speeds and engaged elements of rs."""

    @abstractmethod
    def _settle(self, rs: RollingStart, values: dict[str, float]) -> None:
        """Hold values from t = 0; settle the hydraulics at the speeds of rs."""

    @abstractmethod
    def _piston(self, c: int) -> float:
        """Position of cylinder c's piston now, m."""

    def _pump_torque(self) -> float:
        """What the pumps take from their shaft now, N·m: D/2π · p_out / η_hm."""
        return sum(
            p.displacement / (2.0 * math.pi) * self._pressure(p.out) / p.efficiency_hm
            for p in self.circuit.pumps
        )

    @abstractmethod
    def _pressure(self, node: str) -> float:
        """Pressure at a circuit node now, Pa."""

    # -- plant faults --------------------------------------------------------------------------
    def _checked_fault(self, kind: str, target: str, value: float) -> float:
        valid = plant_fault_targets(self.circuit, kind, self.net)
        if target not in valid:
            what = PLANT_FAULTS[kind].target
            raise ValueError(
                f"plant fault {kind} acts on a {what}: {target!r} is none, "
                f"expected one of {', '.join(valid)}"
            )
        v = float(value)
        ok, expected = _FAULT_VALUES[kind]
        if not (ok(v) or (math.isnan(v) and math.isnan(PLANT_FAULTS[kind].neutral))):
            raise ValueError(f"plant fault {kind} on {target} needs {expected}, not {value!r}")
        return v

    def set_fault(self, kind: str, target: str, value: float) -> None:
        """From the plant's current time on, fault `kind` acts on `target` with `value`;
        the kind's neutral value clears it. Raises ValueError (one sentence, listing the
        valid targets) for an unknown kind or target."""
        v = self._checked_fault(kind, target, value)
        self._apply_fault(kind, target, v)
        if is_neutral(kind, v):
            self.faults.pop((kind, target), None)
        else:
            self.faults[(kind, target)] = v

    def run_faulted(self, t_end: float, schedule: FaultSchedule, dt_out: float = 1e-3) -> Trace:
        """Open loop with faults switched at the given times (t, kind, target, value), sorted by t;
        one trace for the whole run, identical to run() when the schedule is empty."""
        now = self.time
        if not t_end > now:
            raise ValueError(f"the run must end after the plant's time {now:g} s, not {t_end:g} s")
        last = now
        for t, kind, target, value in schedule:
            self._checked_fault(kind, target, value)
            if not last - 1e-12 <= t <= t_end + 1e-12:
                raise ValueError(
                    f"fault switch {kind} on {target} at {t:g} s: the schedule must be sorted "
                    f"by time, within the run ({now:g} s to {t_end:g} s)"
                )
            last = t
        return self._run_schedule(t_end, schedule, dt_out)

    @abstractmethod
    def _apply_fault(self, kind: str, target: str, value: float) -> None:
        """Make the model's equations carry the (checked) fault from now on."""

    @abstractmethod
    def _run_schedule(self, t_end: float, schedule: FaultSchedule, dt_out: float) -> Trace:
        """Open loop to t_end, switching the (checked) faults of the schedule on the way."""

    def _input_trace(
        self, t: np.ndarray, act: Actuation, sampled: dict[str, np.ndarray] | None = None
    ) -> Trace:
        """The inputs at the output instants (or as already sampled by the caller)."""
        tr: Trace = {}
        have = sampled or {}
        for e, sig in zip(self.circuit.eds, act.eds, strict=True):
            key = f"i/{e.name}"
            tr[key] = have[key] if key in have else sig.sample(t)
        for name in self.circuit.routing.mvs:
            cmd, pos = f"mv/{name}", f"pos/{name}"
            tr[cmd] = have[cmd] if cmd in have else act.mv[name].command.sample(t)
            # the valve position after dead time and travel
            tr[pos] = have[pos] if pos in have else act.mv[name].sample(t)
        for name in ("pedal", "brake", "selector", "road/grade", "T/request"):
            tr[f"in/{name}"] = have[name] if name in have else self.signals[name].sample(t)
        return tr


@dataclass
class StartCheck:
    """What the inputs at t = 0 of a rolling start do to the gear's elements."""

    open: list[str]  # elements of the gear left without pack force (they slip)
    extra: list[str]  # elements applied besides the gear's and the lock-up (a tie-up)


def _start_modes(net: Network, rs: RollingStart) -> np.ndarray:
    """Modes at a rolling start: the gear's elements stuck, the rest by their slip (as at
    rest: an unpressurised element at zero slip is freed by the first step)."""
    from gbtest.hydraulics.causal import initial_modes

    modes = initial_modes(net, rs.w)
    modes[list(rs.stuck)] = STUCK
    return modes


def _road(net: Network) -> RoadLoad | None:
    return next((ld for ld in net.loads if isinstance(ld, RoadLoad)), None)


class AcausalPlant(Plant):
    """The reference: lumped volumes at every node, scipy solve_ivp (BDF by default)."""

    model = "acausal"

    def __init__(
        self,
        circuit: str | Path,
        inputs: Mapping[str, Signal],
        method: str = "BDF",
        rtol: float = 1e-6,
        atol: float = 1e-6,
        source: str = "<inputs>",
        held: bool = False,
        vehicle: Mapping[str, float] | None = None,
    ) -> None:
        super().__init__(circuit, inputs, source)
        self.h = 1e-3  # output interval in the closed loop
        if held:
            # Closed loop: every input is set from outside as the run goes on.
            self.held = {k: Held(sig.value(0.0)) for k, sig in self.signals.items()}
            for name in plant_inputs(self.circuit):
                self.held.setdefault(name, Held(0.0))
            self.signals = dict(self.held)
        self._results: list[Any] = []
        # The pack forces drive the elements through their f/<element> inputs.
        self.forces = {c.element: NormalForce(1.0) for c in self.circuit.cylinders}
        net_inputs: dict[str, Signal] = dict(self.signals)
        net_inputs.update({f"f/{k}": f for k, f in self.forces.items()})
        self.net = load_network(self.circuit.mechanics, net_inputs, vehicle_overrides(vehicle))
        check_against(self.circuit, self.net)
        for name, force in self.forces.items():
            e = self.net.element(name)
            force.fn_max = e.fn_max
            if not (isinstance(e.f_normalized, InputRef) and e.f_normalized.target is force):
                raise InputError(
                    self.net.file,
                    f"{e.kind} {name!r}.f_normalized",
                    f"a hydraulically applied element needs the input 'f/{name}'",
                )
        self.act = Actuation(self.circuit, self.signals)
        self.hyd = AcausalHydraulics(self.circuit, self.net, self.forces, self.act)
        self.sim = Simulator(
            self.net, method=method, rtol=rtol, atol=atol, coupling=self.hyd, track_work=False
        )

    @property
    def time(self) -> float:
        return self.sim.t

    def _run_schedule(self, t_end: float, schedule: FaultSchedule, dt_out: float) -> Trace:
        # Each switch ends an integration segment: the solver restarts on the changed model.
        t0 = time.perf_counter()
        grid = np.linspace(0.0, t_end, round(t_end / dt_out) + 1)  # as Simulator.run's own
        results: list[Any] = []
        for t_stop, fault in [*((sw[0], sw) for sw in schedule), (t_end, None)]:
            if t_stop > self.sim.t or (fault is None and not results):
                # the first segment records from the start, as run() does; the later ones
                # after the instant the one before recorded last
                t_eval = grid if not results else grid[grid > self.sim.t + 1e-9]
                results.append(self.sim.run(t_stop, t_eval=t_eval))
            if fault is not None:
                self.set_fault(*fault[1:])
        res = _joined(results)
        self.stats.update(res.stats, wall_s=time.perf_counter() - t0)
        return self._trace_of(res)

    def _apply_fault(self, kind: str, target: str, value: float) -> None:
        hyd, c = self.hyd, self.circuit
        names = plant_fault_targets(c, kind, self.net)
        i = names.index(target)
        if kind == "eds_lag":
            hyd.eds_tau[i] = c.eds[i].tau * value
        elif kind == "eds_stuck":
            hyd.eds_stuck[i] = value
        elif kind == "mv_stuck":
            self.act.stick_mv(target, self.sim.t, value)
        elif kind == "leak":
            hyd.leakage[i] = c.cylinders[i].leakage + value
        elif kind == "pump_delivery":
            hyd.pump_delivery[i] = value
        else:  # mu_factor, freewheel_failed: the friction element itself
            k = self.net.element_index(target)
            e = self.net.friction[k]
            locked_before = e.one_way
            _set_element_fault(e, kind, value)
            if e.one_way and not locked_before:
                self.sim.modes[k] = _relock_mode(e, self.sim.y[: self.net.n])
            # capacities changed: the modes are resolved again where the next segment starts
            self.sim.changed()

    def _start(self, rs: RollingStart) -> None:
        n = self.net.n
        self.sim.y[:n] = rs.w
        self.sim.y[n : 2 * n] = rs.phi
        self.sim.modes = _start_modes(self.net, rs).tolist()

    def _pressure(self, node: str) -> float:
        return float(self.sim.y[self.sim.ih + self.hyd.node_ix[node]])

    def _settle(self, rs: RollingStart, values: dict[str, float]) -> None:
        for name, v in values.items():
            self.held[name].start_at(v)
        self.sim.y[self.sim.ih :] = self.hyd.settled(rs.w, SETTLE_S, rtol=self.sim.rtol)

    def _piston(self, c: int) -> float:
        return float(self.sim.y[self.sim.ih + self.hyd.ix0 + c])

    # -- closed loop (the plant advances between controller instants) ---------------------
    def reserve(self, duration: float) -> None:
        return None

    def warm_up(self) -> None:
        return None

    @property
    def w(self) -> np.ndarray:
        return np.asarray(self.sim.y[: self.net.n])

    @property
    def recorded_steps(self) -> int:
        return sum(len(r.t) for r in self._results)

    def advance(self, t_end: float, values: Mapping[str, float]) -> dict[str, float]:
        """Hold these input values from now to t_end; the newest outputs (speeds)."""
        now = self.sim.t
        for name, v in values.items():
            held = self.held[name]
            if v != held.value(now) and not name.startswith("i/"):
                # A step at the segment's start is no time event of it: the normal forces
                # that the driver's inputs set (brake, grade) and the routing that the lever
                # and the MVs set are made consistent there instead.
                self.sim.changed()
            held.set(now, v)
        k0, k1 = round(now / self.h), round(t_end / self.h)
        grid = np.asarray(self.h * np.arange(k0 + 1, k1 + 1), dtype=np.float64)
        res = self.sim.run(t_end, t_eval=grid)
        self._results.append(res)
        self.stats.update(res.stats)
        return {f"w/{name}": float(res.w[-1, i]) for name, i in self.net.index.items()}

    def output(self, row: Mapping[str, float], name: str) -> float:
        return float(row[name])

    def trace(self) -> Trace:
        if not self._results:
            return {"t": np.zeros(0)}
        return self._trace_of(_joined(self._results))

    def _trace_of(self, res: Any) -> Trace:
        net, hyd = self.net, self.hyd
        assert res.extra is not None
        H = res.extra
        tr: Trace = {"t": res.t}
        for i, name in enumerate(hyd.nodes):
            key = name.replace("cyl/", "")
            tr[f"p/{key}"] = H[:, i]
        for c, cyl in enumerate(hyd.cyl):
            tr[f"x/{cyl.name}"] = H[:, hyd.ix0 + c]
        tr["V/pump"] = H[:, hyd.iq0]
        tr["V/tank"] = H[:, hyd.iq0 + 1]
        _mech_trace(tr, net, res.w, res.a, res.modes, res.tau, res.constraint_torques)
        tr.update(self._input_trace(res.t, self.act))
        return tr


def _joined(rs: list[Any]) -> Any:
    """Consecutive simulator results as one (events and statistics of the last)."""
    from dataclasses import replace

    if len(rs) == 1:
        return rs[0]
    cat = {
        key: np.concatenate([getattr(r, key) for r in rs])
        for key in ("t", "w", "phi", "a", "modes", "tau", "constraint_torques",
                    "work_loads", "work_friction", "extra")
    }  # fmt: skip
    return replace(rs[-1], **cat)


def _mech_trace(
    tr: Trace,
    net: Network,
    w: np.ndarray,
    a: np.ndarray,
    modes: np.ndarray,
    tau: np.ndarray,
    lam: np.ndarray,
) -> None:
    for name, i in net.index.items():
        tr[f"w/{name}"] = w[:, i]
    for k, e in enumerate(net.friction):
        tr[f"mode/{e.name}"] = modes[:, k].astype(float)
        tr[f"tau/{e.name}"] = tau[:, k]
    gb = gearbox_of(net)
    for j, con in enumerate(net.constraints):
        tr[f"T/{con.name}"] = lam[:, j]
        if net.index[gb.output] in con.coefs and len(con.coefs) == 2:
            tr["T/out"] = lam[:, j]
    road = _road(net)
    if road is not None:
        tr["v/vehicle"] = w[:, road.shaft] * road.radius
        tr["a/vehicle"] = a[:, road.shaft] * road.radius
    tr["gear/actual"] = gear_numbers(modes, net, gb)


class CausalPlant(Plant):
    """The real-time model: fixed causality, fixed step (1 ms by default), compiled step."""

    model = "causal"

    def __init__(
        self,
        circuit: str | Path,
        inputs: Mapping[str, Signal],
        step: float = 1e-3,
        source: str = "<inputs>",
        vehicle: Mapping[str, float] | None = None,
    ) -> None:
        super().__init__(circuit, inputs, source)
        from gbtest.hydraulics.causal import initial_modes, pack

        self.h = step
        self.net = load_network(
            self.circuit.mechanics, dict(self.signals), vehicle_overrides(vehicle)
        )
        check_against(self.circuit, self.net)
        self.act = Actuation(self.circuit, self.signals)
        self.packed = pack(self.circuit, self.net, step)
        self.step_index = 0  # steps taken: time is step_index * h, exactly, across runs
        self.w = self.net.project(np.array([s.w0 for s in self.net.shafts], dtype=float), ())
        self.phi = np.array([s.phi0 for s in self.net.shafts], dtype=float)
        self.modes = initial_modes(self.net, self.w)
        self.xcyl = np.array(
            [-c.spring_preload / (c.spring_rate + c.pack_stiffness) for c in self.circuit.cylinders]
        )
        self.pcmd = np.zeros(len(self.circuit.eds))
        self.pnode = np.zeros(len(self.packed.nodes))
        self.pcyl = np.zeros(len(self.circuit.cylinders))
        mvs = [
            next(m for m in self.circuit.mvs if m.name == name) for name in self.circuit.routing.mvs
        ]
        # dead times and travel, s; the position a stuck spool sits at (NaN: free)
        rows = [[m.on_delay, m.off_delay, m.travel, math.nan] for m in mvs]
        self.mv_r = np.array(rows, dtype=float).reshape(len(mvs), 4)
        self.mv_s = np.zeros((len(mvs), 3))
        for j, name in enumerate(self.circuit.routing.mvs):
            m0 = 1.0 if self.signals.get(f"mv/{name}", Constant(0.0)).value(0.0) > 0.5 else 0.0
            self.mv_s[j] = (m0, m0, -1.0)  # settled at the initial command
        from gbtest.hydraulics.causal import INPUT_COLUMNS

        names = [*INPUT_COLUMNS, *(f"i/{e.name}" for e in self.circuit.eds)]
        names += [f"mv/{name}" for name in self.circuit.routing.mvs]
        self.column = {name: j for j, name in enumerate(names)}
        self.held = np.array(
            [self.signals[k].value(0.0) if k in self.signals else 0.0 for k in names]
        )
        # Output columns, as the kernel records them.
        self.out_col: dict[str, int] = {}
        col = 1
        for name in self.packed.nodes:
            self.out_col[f"p/{name}"] = col
            col += 1
        for cyl in self.circuit.cylinders:
            self.out_col[f"p/{cyl.name}"], self.out_col[f"x/{cyl.name}"] = col, col + 1
            col += 2
        w0 = col
        col += 2 * self.net.n
        for name, i in self.net.index.items():  # every name of a shaft, joined ones too
            self.out_col[f"w/{name}"] = w0 + 2 * i
        for name in self.circuit.routing.mvs:
            self.out_col[f"pos/{name}"] = col
            col += 1
        nf = len(self.net.friction)
        self.nout = col + 2 * nf + self.packed.nc
        self._unsettled = np.zeros(1, dtype=np.int64)
        self._out_buf = np.zeros((0, self.nout))
        self._in_buf = np.zeros((0, len(self.column)))
        self._filled = 0

    def _steps(self, t_end: float, dt_out: float) -> tuple[int, int]:
        h = self.h
        end_index = round(t_end / h)
        stride = round(dt_out / h)
        for what, value, n_h in (
            ("duration", t_end, end_index),
            ("output interval", dt_out, stride),
        ):
            if n_h < 1 or abs(n_h * h - value) > 1e-9 * max(1.0, value):
                raise InputError(
                    self.source,
                    "plant.step",
                    f"the step {h:g} s must divide the {what} {value:g} s",
                )
        nsteps = end_index - self.step_index
        if nsteps % stride:
            raise InputError(self.source, "plant.step", "runs must end on an output instant")
        return nsteps, stride

    def _kernel(
        self,
        inputs: np.ndarray,
        stride: int,
        out: np.ndarray | None = None,
        phase: int = 0,
        frozen: bool = False,
    ) -> np.ndarray:
        """Step the compiled model over the input rows; the recorded outputs (into ``out``
        when given, so that a paced loop allocates nothing per step). ``phase``: steps taken
        since the last output instant, for a run continued off the output grid."""
        from gbtest.hydraulics.causal_kernel import run_steps

        pk, ar = self.packed, self.packed.arrays
        nsteps = inputs.shape[0]
        if out is None:
            out = np.zeros((nsteps // stride, self.nout))
        unsettled = self._unsettled
        unsettled[0] = 0
        run_steps(
            nsteps, self.h, self.step_index, self.w, self.phi, self.modes, self.xcyl, self.pcmd,
            self.pnode, self.pcyl,
            inputs, ar["A_all"], ar["B_all"], ar["P_all"], ar["G_all"], pk.nc,
            ar["fint"], ar["freal"], ar["fmu"], ar["eng_i"], ar["eng_r"], ar["eng_tab"],
            ar["conv_i"], ar["conv_tab"], ar["veh_i"], ar["veh_r"], ar["sd_i"], ar["sd_r"],
            ar["pump_i"], ar["pump_r"], ar["ops_i"], ar["ops_r"], ar["eds_r"], ar["cyl_i"],
            ar["cyl_r"], ar["route"], self.mv_r, self.mv_s, pk.pl2, out, stride, phase, unsettled,
            frozen,
        )  # fmt: skip
        self.step_index += nsteps
        if unsettled[0]:
            raise SimulationError(
                f"{self.net.file}: the friction modes did not settle in {unsettled[0]} steps"
            )
        return out

    def warm_up(self) -> None:
        """Load the compiled step now (a zero-step call), not inside a paced loop."""
        self._kernel(np.zeros((0, len(self.column))), 1)

    @property
    def time(self) -> float:
        return self.step_index * self.h

    def _run_schedule(self, t_end: float, schedule: FaultSchedule, dt_out: float) -> Trace:
        """Open loop: the inputs are the signals given at construction; the run is stepped in
        pieces between the fault switches (chunked runs are bit-identical to one run)."""
        from gbtest.hydraulics.causal import sample_inputs

        h, k0 = self.h, self.step_index
        nsteps, stride = self._steps(t_end, dt_out)
        cuts = []
        for t, kind, target, _ in schedule:
            k = round(t / h)
            if abs(k * h - t) > 1e-9 * max(1.0, t):
                raise ValueError(
                    f"fault switch {kind} on {target} at {t:g} s: the causal plant switches "
                    f"faults on its steps, multiples of {h:g} s"
                )
            cuts.append(k - k0)
        ts = h * (k0 + np.arange(nsteps))
        t0 = time.perf_counter()
        inputs = sample_inputs(self.act, self.signals, ts)
        t1 = time.perf_counter()
        out = np.zeros((nsteps // stride, self.nout))
        a = 0  # steps of this run taken
        for b, switch in [*zip(cuts, schedule, strict=True), (nsteps, None)]:
            if b > a:
                self._kernel(inputs[a:b], stride, out[a // stride : b // stride], a % stride)
                a = b
            if switch is not None:
                self.set_fault(*switch[1:])
        t2 = time.perf_counter()
        self.stats.update(steps=nsteps, kernel_s=t2 - t1, wall_s=t2 - t0)
        return self._trace(out, inputs[stride - 1 :: stride])

    def _apply_fault(self, kind: str, target: str, value: float) -> None:
        from gbtest.hydraulics.causal import eds_decay, pack_friction

        ar, c = self.packed.arrays, self.circuit
        names = plant_fault_targets(c, kind, self.net)
        i = names.index(target)
        if kind == "eds_lag":
            ar["eds_r"][i, 4] = eds_decay(self.h, c.eds[i].tau * value)
        elif kind == "eds_stuck":
            ar["eds_r"][i, 5] = value
        elif kind == "mv_stuck":
            self.mv_r[i, 3] = value
        elif kind == "leak":
            ar["cyl_r"][i, 5] = c.cylinders[i].leakage + value
        elif kind == "pump_delivery":
            ar["pump_r"][3] = value  # the causal model has one pump (checked when packed)
        else:  # mu_factor, freewheel_failed: the friction element, packed again
            k = self.net.element_index(target)
            e = self.net.friction[k]
            locked_before = e.one_way
            _set_element_fault(e, kind, value)
            pack_friction(e, k, ar["fint"], ar["freal"], ar["fmu"])
            if e.one_way and not locked_before:
                self.modes[k] = _relock_mode(e, self.w)
                # locked, it joins the constraints at once (the kernel projects only when a
                # mode changes inside a step)
                self.w[:] = self.net.project(self.w, self.net.stuck_of(self.modes.tolist()))

    def _start(self, rs: RollingStart) -> None:
        self.w[:] = rs.w
        self.phi[:] = rs.phi
        self.modes[:] = _start_modes(self.net, rs)

    def _pressure(self, node: str) -> float:
        return float(self.pnode[self.packed.nodes.index(node)])

    def _settle(self, rs: RollingStart, values: dict[str, float]) -> None:
        for name, v in values.items():
            self.held[self.column[name]] = v
        for j, name in enumerate(self.circuit.routing.mvs):
            m0 = 1.0 if self.held[self.column[f"mv/{name}"]] > 0.5 else 0.0
            self.mv_s[j] = (m0, m0, -1.0)  # settled at the first command
        n = round(SETTLE_S / self.h)
        self._kernel(np.tile(self.held, (n, 1)), n, frozen=True)
        self.step_index = 0  # the settling took no time of the run

    def _piston(self, c: int) -> float:
        return float(self.xcyl[c])

    def reserve(self, duration: float) -> None:
        """Allocate the record of a closed-loop run of this duration up front (what is
        recorded already is kept)."""
        n = max(round(duration / self.h) + 1, self._filled)
        # Filled, not np.zeros: zeros are mapped lazily, and touching a fresh page in a paced
        # run costs a page fault on the clock (milliseconds in a virtual machine).
        out, inp = np.full((n, self.nout), 0.0), np.full((n, len(self.column)), 0.0)
        out[: self._filled] = self._out_buf[: self._filled]
        inp[: self._filled] = self._in_buf[: self._filled]
        self._out_buf, self._in_buf = out, inp

    @property
    def recorded_steps(self) -> int:
        return self._filled

    def advance(self, t_end: float, values: Mapping[str, float]) -> np.ndarray:
        """Closed loop: hold these input values (the rest as before) up to t_end; the newest
        output row. The rows are kept; ``trace()`` assembles them."""
        nsteps, _ = self._steps(t_end, self.h)
        for name, v in values.items():
            self.held[self.column[name]] = v
        i0 = self._filled
        if i0 + nsteps > len(self._out_buf):
            self.reserve(2.0 * max(t_end, 1.0))
        inputs = self._in_buf[i0 : i0 + nsteps]
        inputs[:] = self.held
        out = self._kernel(inputs, 1, self._out_buf[i0 : i0 + nsteps])
        self._filled = i0 + nsteps
        return np.asarray(out[-1])

    def output(self, row: np.ndarray, name: str) -> float:
        """One named output (``p/line``, ``w/IN``, ...) from an output row."""
        return float(row[self.out_col[name]])

    def trace(self) -> Trace:
        n = self._filled
        return self._trace(self._out_buf[:n].copy(), self._in_buf[:n].copy())

    def _trace(self, out: np.ndarray, held_inputs: np.ndarray) -> Trace:
        pk = self.packed
        n, nf = self.net.n, len(self.net.friction)
        tr: Trace = {"t": out[:, 0]}
        for name, col in self.out_col.items():
            tr[name] = out[:, col]
        col = self.out_col["w/" + self.net.shafts[0].name]
        w = out[:, col : col + 2 * n : 2]
        a = out[:, col + 1 : col + 2 * n : 2]
        col += 2 * n + len(self.circuit.routing.mvs)
        modes = out[:, col : col + 2 * nf : 2].astype(int)
        tau = out[:, col + 1 : col + 2 * nf : 2]
        col += 2 * nf
        lam = out[:, col : col + pk.nc]
        _mech_trace(tr, self.net, w, a, modes, tau, lam)
        # The inputs held over each step, recorded at the step's end (the output instant).
        held = {name: held_inputs[: len(tr["t"]), j] for name, j in self.column.items()}
        held |= {k: v for k, v in tr.items() if k.startswith("pos/")}
        tr.update(self._input_trace(tr["t"], self.act, held))
        return tr


def make_plant(
    model: str,
    circuit: str | Path,
    inputs: Mapping[str, Signal],
    source: str = "<inputs>",
    **opts: Any,
) -> Plant:
    """A plant of the named model; options that belong to the other model are ignored."""
    if model == "acausal":
        keep = {k: v for k, v in opts.items() if k in ("method", "rtol", "atol", "vehicle")}
        return AcausalPlant(circuit, inputs, source=source, **keep)
    if model == "causal":
        keep = {k: v for k, v in opts.items() if k in ("step", "vehicle")}
        return CausalPlant(circuit, inputs, source=source, **keep)
    raise InputError(source, "model", f"expected one of {', '.join(MODELS)}")
