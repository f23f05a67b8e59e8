"""The Plant contract: what every plant formulation takes (inputs as signals of time), gives
(named outputs, SI) and does (open-loop runs, closed-loop steps, rolling starts, plant faults).

Inputs:

    i/<EDS>          EDS currents, A            mv/<MV>          shift solenoids, 0/1
                     (the circuit's EDS and MV names: i/EDS1, mv/MV1, ... for the 5HP24)
    selector         lever P/R/N/D (codes 0-3)  pedal            accelerator, 0..1
    brake            service brake, 0..1        road/grade       rise/run
    T/request        engine torque limit from the controller, N·m
    road/friction    the road's grip over dry asphalt's (1; wet about 0.5), for the tyres

Outputs: ``p/<cylinder>``, ``p/line``, ``p/<node>``, ``x/<cylinder>``, ``w/<shaft>``,
``mode/<element>``, ``tau/<element>``, ``T/out`` (gearbox output torque), ``a/vehicle``,
``v/vehicle``, ``v/wheel_slip`` (driven wheels over the road, where the network has tyres),
``gear/actual``, ``T/oil`` (the sump's temperature, °C: a state where the circuit has a
``[thermal]`` table, else the starting temperature held), and the inputs themselves.

The contract, the same for every formulation (the models by name: ``gbtest.plant.models``):

    run(t_end)                   open loop on the input signals given at construction
    advance(t_end, values)       closed loop (a plant made with closed_loop=True): hold these
                                 input values up to t_end; the newest ``Outputs``
    output(name), outputs        the newest value of one output, all of them
    trace()                      what the advances recorded, as one trace
    reserve(duration), warm_up() make a paced closed loop allocate and compile nothing on the
                                 clock (nothing to do where a formulation needs nothing)
    time, h, recorded_steps      the plant's time, its output interval in the closed loop, and
                                 the instants the advances recorded

Plant faults (``gbtest.plant.faults``) act the same way on every formulation:
``set_fault(kind, target, value)`` switches one from the plant's current time on (its
neutral value clears it), ``run_faulted`` runs open loop with faults switched at given
times, and ``schedule_faults`` hands the plant the switches of a whole run, which ``run``
and ``advance`` then make on the way. When a switch happens is the plant's business: a
fixed-step formulation makes it on its step nearest the instant asked for.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import ClassVar

import numpy as np

from gbtest.errors import InputError
from gbtest.hydraulics.actuation import SELECTOR_CODE, Actuation
from gbtest.hydraulics.circuit import Circuit, load_circuit
from gbtest.hydraulics.thermal import set_oil_temperature
from gbtest.mechanics.engine import NO_LIMIT
from gbtest.mechanics.friction import STUCK
from gbtest.mechanics.gearbox import gear_numbers, gearbox_of
from gbtest.mechanics.initial import InitialState, RollingStart, lockup_clutches, rolling_start
from gbtest.mechanics.network import Network
from gbtest.mechanics.vehicle import ROAD_FRICTION, RoadLoad
from gbtest.parameters import Parameters
from gbtest.plant.causal_pack import initial_modes
from gbtest.plant.faults import (
    _FAULT_VALUES,
    PLANT_FAULTS,
    FaultSchedule,
    is_neutral,
    plant_fault_targets,
)
from gbtest.signals import Constant, Signal
from gbtest.trace import Trace

# s within which a fault switch counts as due at the plant's time: the closed loop's instants
# are sums of steps, the switch instants decimal numbers from a scenario file
SWITCH_TOL = 1e-9
# s a rolling start lets the hydraulics settle with the drivetrain held: several fill times of
# the largest cylinder and EDS lags, so that every engaged element starts at its pressure
SETTLE_S = 1.0

DEFAULT_INPUTS: dict[str, float] = {
    "pedal": 0.0,
    "brake": 0.0,
    "road/grade": 0.0,
    "T/request": NO_LIMIT,
    "selector": SELECTOR_CODE["N"],
    "road/friction": 1.0,
}


OUTPUT_S = 1e-3  # s between the samples of a trace
OIL_TEMP_C = 80.0  # °C: a warm gearbox, where a run starts unless told otherwise

# The values each input may take (the driver's as fractions of full travel, the grade as
# rise/run, ±40 %, the [initial] grade's range too): a signal outside them is an input error, not a
# plant to run. EDS currents are not negative; an MV is off (0) or on (1).
INPUT_RANGES: dict[str, tuple[float, float]] = {
    "pedal": (0.0, 1.0),
    "brake": (0.0, 1.0),
    "road/grade": (-0.4, 0.4),
    "T/request": (0.0, math.inf),
    "road/friction": ROAD_FRICTION,
}
PREFIX_RANGES: dict[str, tuple[float, float]] = {"i/": (0.0, math.inf), "mv/": (0.0, 1.0)}


def input_range(name: str) -> tuple[float, float] | None:
    """The values the named input may take (None: the selector, whose codes are checked as
    lever positions)."""
    if name in INPUT_RANGES:
        return INPUT_RANGES[name]
    return next((r for p, r in PREFIX_RANGES.items() if name.startswith(p)), None)


def plant_inputs(circuit: Circuit) -> set[str]:
    """The names of every input of a plant built on this circuit."""
    known = set(DEFAULT_INPUTS) | {f"i/{e.name}" for e in circuit.eds}
    return known | {f"mv/{m.name}" for m in circuit.mvs}


class Outputs(Mapping[str, float]):
    """The named outputs of one instant (``p/line``, ``w/IN``, ...), read-only: a row of
    values and the column of each name, both the plant's own and not copied (the record of a
    run keeps its rows), so that the 1 kHz loop pays for a lookup, not for a dict."""

    __slots__ = ("_columns", "_row")

    def __init__(self, row: np.ndarray, columns: Mapping[str, int]) -> None:
        self._row = row
        self._columns = columns

    def __getitem__(self, name: str) -> float:
        value: float = self._row.item(self._columns[name])  # a Python float, as float(row[i])
        return value

    output = __getitem__

    def __iter__(self) -> Iterator[str]:
        return iter(self._columns)

    def __len__(self) -> int:
        return len(self._columns)


class Plant(ABC):
    """Gearbox hydraulics and drivetrain, driven by actuator and driver inputs."""

    model: ClassVar[str] = ""
    # the options a model takes (beside circuit, inputs, source, closed_loop and vehicle),
    # with their defaults: ``gbtest.plant.models`` refuses the others
    OPTIONS: ClassVar[Mapping[str, float | str]] = {}
    realtime: ClassVar[bool] = False  # fast enough to be paced to the wall clock
    net: Network
    h: float  # s, the output interval of the closed loop (one recorded instant per h)

    def __init__(
        self,
        circuit: str | Path,
        inputs: Mapping[str, Signal],
        source: str = "<inputs>",
        closed_loop: bool = False,
        parameters: Parameters | None = None,
        oil_temp_c: float = OIL_TEMP_C,
    ) -> None:
        self.parameters = parameters or Parameters()  # what the scenario sets of the files
        self.circuit: Circuit = load_circuit(circuit, self.parameters)
        self.source = source
        self.oil_temp_c = oil_temp_c  # °C at the start (a state where the circuit has [thermal])
        self.closed_loop = closed_loop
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
        self.stats: dict[str, float] = {}  # steps, solver counts, seconds
        self.faults: dict[tuple[str, str], float] = {}  # active: (kind, target) -> value
        self._rolling: RollingStart | None = None
        self._state = InitialState()
        self._pending: list[tuple[float, str, str, float]] = []  # fault switches to make
        self._outputs: Outputs | None = None  # the last advance's

    def _oil_setup(self) -> None:
        """Once the network is loaded: what warms the oil, and every temperature-dependent
        parameter at the starting temperature."""
        th = self.circuit.thermal
        self.net.heated = frozenset(th.heated_by) if th is not None else frozenset()
        if th is not None and self.oil_temp_c < th.coolant_c:
            # a cold start: the engine's coolant is as cold as the oil, and warms over
            # minutes, longer than a run [E]
            self.circuit.thermal = replace(th, coolant_c=self.oil_temp_c)
        set_oil_temperature(self.circuit, self.net, self.oil_temp_c)

    def run(self, t_end: float, dt_out: float = OUTPUT_S) -> Trace:
        """Open loop from the plant's time (t = 0 but for a continued run) to t_end (s);
        outputs every dt_out. The scheduled fault switches due by t_end are made on the way."""
        due = [sw for sw in self._pending if sw[0] <= t_end + 1e-12]
        del self._pending[: len(due)]
        return self._run_schedule(t_end, due, dt_out)

    @property
    @abstractmethod
    def time(self) -> float:
        """The plant's current time, s."""

    # -- the closed loop -----------------------------------------------------------------------
    def advance(self, t_end: float, values: Mapping[str, float]) -> Outputs:
        """Hold these input values (the others as before) from the plant's time to t_end;
        the newest outputs. The fault switches scheduled on the way are made at their
        instants. Only a plant made with closed_loop=True advances."""
        if not self.closed_loop:
            raise ValueError(
                f"a {self.model} plant made for the open loop runs, it does not advance: "
                "make it with closed_loop=True"
            )
        if self._pending:
            self._switch_due()
        self._outputs = self._advance(t_end, values)
        return self._outputs

    @abstractmethod
    def _advance(self, t_end: float, values: Mapping[str, float]) -> Outputs:
        """advance, the switches due now made: hold the values from now on, make the
        scheduled switches due before t_end at their instants."""

    @property
    def outputs(self) -> Outputs:
        """The newest outputs: the last advance's, before the first the speeds of the
        plant's initial (or rolling-start) state."""
        if self._outputs is not None:
            return self._outputs
        return Outputs(self._speeds(), {f"w/{name}": i for name, i in self.net.index.items()})

    def output(self, name: str) -> float:
        """The newest value of one named output."""
        return self.outputs[name]

    @abstractmethod
    def _speeds(self) -> np.ndarray:
        """The shaft speeds now, rad/s, by shaft index."""

    @abstractmethod
    def trace(self) -> Trace:
        """What the advances recorded, as one trace (with the inputs held)."""

    def trace_from(self, row: int) -> Trace:
        """The rows of ``trace()`` from ``row`` on, for a live view of a run under way (a
        formulation that records in arrays reads only those rows)."""
        return {name: values[row:] for name, values in self.trace().items()}

    @property
    @abstractmethod
    def recorded_steps(self) -> int:
        """The instants the advances recorded so far."""

    def reserve(self, duration: float) -> None:
        """Make room for the record of a closed-loop run of this duration now, not on the
        clock (a formulation that records in lists needs nothing)."""
        return None

    def warm_up(self) -> None:
        """Load or compile what the first step needs now, not on the clock."""
        return None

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

    # -- when fault switches happen ------------------------------------------------------------
    def schedule_faults(self, schedule: FaultSchedule) -> None:
        """Hand the plant the fault switches (t, kind, target, value) of a whole run, sorted
        by t: those due now act at once (before a rolling start: while it settles), the
        others on the way of ``run`` and ``advance``, each at ``_switch_time(t)``. Raises
        ValueError (one sentence) for an unknown fault or an unsorted schedule."""
        last = self._pending[-1][0] if self._pending else self.time
        for t, kind, target, value in schedule:
            self._checked_fault(kind, target, value)
            if not t >= last - 1e-12:
                raise ValueError(
                    f"fault switch {kind} on {target} at {t:g} s: the schedule must be sorted "
                    f"by time, from the plant's time {self.time:g} s on"
                )
            last = t
        self._pending += schedule
        self._switch_due()

    def _switch_time(self, t: float) -> float:
        """The instant the plant makes a switch asked for at t (exactly t: a variable-step
        formulation ends a segment there)."""
        return t

    def _switch_due(self) -> None:
        """Make the scheduled switches due at the plant's time."""
        now = self.time + SWITCH_TOL
        while self._pending and self._switch_time(self._pending[0][0]) <= now:
            self.set_fault(*self._pending.pop(0)[1:])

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

    def run_faulted(self, t_end: float, schedule: FaultSchedule, dt_out: float = OUTPUT_S) -> Trace:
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


def start_modes(net: Network, rs: RollingStart) -> np.ndarray:
    """Modes at a rolling start: the gear's elements stuck, the rest by their slip (as at
    rest: an unpressurised element at zero slip is freed by the first step)."""
    modes = initial_modes(net, rs.w)
    modes[list(rs.stuck)] = STUCK
    return modes


def road_of(net: Network) -> RoadLoad | None:
    return next((ld for ld in net.loads if isinstance(ld, RoadLoad)), None)


def mech_trace(
    tr: Trace,
    net: Network,
    w: np.ndarray,
    a: np.ndarray,
    modes: np.ndarray,
    tau: np.ndarray,
    lam: np.ndarray,
    gear: np.ndarray | None = None,
) -> None:
    """The drivetrain's signals of a trace from its recorded arrays (``gear``: gear/actual as
    gear_numbers gives it, when the caller has it already)."""
    for name, i in net.index.items():
        tr[f"w/{name}"] = w[:, i]
    for k, e in enumerate(net.friction):
        tr[f"mode/{e.name}"] = np.asarray(modes[:, k], dtype=float)  # a float record's own
        tr[f"tau/{e.name}"] = tau[:, k]
    gb = gearbox_of(net)
    for j, con in enumerate(net.constraints):
        tr[f"T/{con.name}"] = lam[:, j]
        if net.index[gb.output] in con.coefs and len(con.coefs) == 2:
            tr["T/out"] = lam[:, j]
    road = road_of(net)
    if road is not None:
        tr["v/vehicle"] = w[:, road.shaft] * road.radius
        tr["a/vehicle"] = a[:, road.shaft] * road.radius
        for e in net.friction:
            if e.rolls:  # the driven wheels' slip speed over the road, m/s
                tr["v/wheel_slip"] = (w[:, e.b] - w[:, e.a]) * road.radius
    tr["gear/actual"] = gear_numbers(modes, net, gb) if gear is None else gear
