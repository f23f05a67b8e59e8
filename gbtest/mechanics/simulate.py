"""Event-driven simulation of a rotational network with coupled stick/slip friction.

Between events the mode of every friction element is fixed, and the network is an ODE in the
shaft speeds and angles whose accelerations come from the cached solve of that mode
configuration. Events end an integration segment:

* time events: discontinuities of any signal and zero crossings of the normal forces, known
  in advance from the signals themselves;
* state events: the slip of a sliding element crossing zero, and the torque of a stuck element
  reaching its static capacity.

At every event the modes are iterated to a consistent set (the MSL "event iteration"): free and
engaging elements first, then elements that re-stick, then the one stuck element that is most
overloaded breaks away, and so on until nothing changes. No friction law is regularised, so the
number of degrees of freedom changes with the modes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import scipy

from gbtest import progress
from gbtest.errors import SimulationError
from gbtest.mechanics.friction import (
    BACKWARD,
    FORWARD,
    FREE,
    MODE_NAMES,
    STUCK,
    W_ZERO,
    engaging_mode,
    film_drag,
)
from gbtest.mechanics.network import Network, Vector
from gbtest.mechanics.solvers import solver

# Breakaway is tested against a capacity this much smaller, since the root finder stops just
# before the threshold (docs/mechanics.md §2.8, lesson 1). A group whose own breakaway event
# ended the segment breaks away whatever the margin left: the root finder resolves time only
# to a few ulps, and where the capacity collapses (a piston leaving its pack) that is more
# than this fraction of it.
BREAKAWAY_RTOL = 1e-6
# ... and only under a torque above this (N·m): below it the torque of a stuck element is
# round-off of the mode solve. A brake applied with zero normal force on a shaft at rest
# (brake F in N once its freewheel failed) would otherwise break away on that noise, re-stick
# at once and chatter at that instant.
TAU_ZERO = 1e-9
MAX_ITERATIONS = 200
MAX_EVENTS_AT_ONE_INSTANT = 50
IMPLICIT = ("BDF", "Radau", "LSODA")


@dataclass
class ModeEvent:
    t: float
    element: str
    old: int
    new: int

    def __str__(self) -> str:
        return f"{self.t:.6f} s {self.element}: {MODE_NAMES[self.old]} -> {MODE_NAMES[self.new]}"


@dataclass
class Result:
    """Sampled trajectories of one run (SI units) and the list of mode changes."""

    network: Network
    t: Vector
    w: Vector  # (N, shafts) rad/s
    phi: Vector  # (N, shafts) rad
    a: Vector  # (N, shafts) rad/s²
    modes: Vector  # (N, elements) int
    tau: Vector  # (N, elements) N·m, MSL sign (+ on flange a)
    constraint_torques: Vector  # (N, fixed constraints) N·m, multipliers of gears and sets
    work_loads: Vector  # (N, loads) J delivered into the shafts
    work_friction: Vector  # (N, elements) J delivered into the shafts (<= 0)
    work_mesh: Vector  # (N,) J the gear meshes dissipated (>= 0; 0 when not tracked)
    events: list[ModeEvent] = field(default_factory=list)
    stats: dict[str, int] = field(default_factory=dict)
    extra: Vector | None = None  # (N, coupling states)

    def speed(self, shaft: str) -> Vector:
        return self.w[:, self.network.index[shaft]]

    def angle(self, shaft: str) -> Vector:
        return self.phi[:, self.network.index[shaft]]

    def slip(self, element: str) -> Vector:
        e = self.network.element(element)
        wa = self.w[:, e.a] if e.a >= 0 else 0.0
        return np.asarray(self.w[:, e.b] - wa, dtype=float)

    def mode(self, element: str) -> Vector:
        return self.modes[:, self.network.element_index(element)]

    def torque(self, element: str) -> Vector:
        return self.tau[:, self.network.element_index(element)]

    def changes(self, element: str) -> list[ModeEvent]:
        name = self.network.element(element).name
        return [ev for ev in self.events if ev.element == name]

    def kinetic_energy(self) -> Vector:
        J = self.network.J()
        return np.asarray(0.5 * (self.w**2) @ J, dtype=float)

    def potential_energy(self) -> Vector:
        out = np.zeros(len(self.t))
        for ld in self.network.loads:
            pe = getattr(ld, "potential_energy", None)
            if pe is not None:
                out += np.array([pe(row) for row in self.phi])
        return out


class Coupling(Protocol):
    """A subsystem integrated together with the network (the hydraulics of a plant).

    Its states follow the network's in the state vector. It may apply torques to shafts and
    set the normal forces of friction elements (through signals it owns), and it owns the
    free/engaged state of the elements it actuates, switched at its own state events.
    """

    n_states: int

    def y0(self) -> Vector: ...

    def atol(self) -> Vector:
        """Absolute tolerance of each of its states (their scale differs: Pa, m, m³)."""
        ...

    def prepare(self, t: float, w: Vector, h: Vector) -> None:
        """Compute what the network reads (normal forces, drive torques) at this state."""

    def add_torques(self, t: float, w: Vector, h: Vector, F: Vector) -> None: ...

    def rhs(self, t: float, w: Vector, h: Vector, out: Vector, heat_w: float) -> None:
        """Its state derivatives into out; heat_w: what the network dissipates into the oil
        (Network.heated), W."""

    def jacobian(
        self, t: float, w: Vector, h: Vector, modes: Sequence[int], J: Vector, A: Vector
    ) -> None:
        """Fill the coupled blocks of the full Jacobian J; A maps shaft torques to accelerations."""

    def is_free(self, element: int) -> bool | None:
        """Whether it holds this friction element free; None if it does not actuate it."""

    def state_events(self, sim: Simulator) -> list[StateEvent]: ...

    def time_events(self, t0: float, t1: float) -> list[float]: ...


class StateEvent(Protocol):
    """A zero-crossing function for solve_ivp that ends the segment: the simulator's own and
    a coupling's."""

    terminal: bool
    direction: float

    def __call__(self, t: float, y: Vector) -> float: ...

    def trigger(self) -> int | None: ...  # the friction element to re-check, if any


class _StateEvent:
    """A zero-crossing function for solve_ivp that ends the segment (terminal)."""

    terminal = True
    direction = -1.0

    def __init__(self, sim: Simulator, element: int) -> None:
        self.sim = sim
        self.element = element
        self.e = sim.net.friction[element]

    def __call__(self, t: float, y: Vector) -> float:
        raise NotImplementedError

    def trigger(self) -> int | None:
        """Called when it ends a segment: the friction element to re-check, if any."""
        return self.element


class _SlipCrossing(_StateEvent):
    """A sliding element's slip reaching zero."""

    def __init__(self, sim: Simulator, element: int, mode: int) -> None:
        super().__init__(sim, element)
        self.direction = -1.0 if mode == FORWARD else 1.0

    def __call__(self, t: float, y: Vector) -> float:
        e = self.e  # FrictionElement.w_rel, read off the state: the solver calls it every step
        wa = float(y[e.a]) if e.a >= 0 else 0.0
        return float(y[e.b]) - wa


class _Breakaway(_StateEvent):
    """A stuck element's torque reaching its static capacity. Elements stuck in parallel
    (between the same two shafts) count as one: how the solve splits their common torque is
    arbitrary, so only their summed torque against their summed capacity means anything."""

    def __init__(self, sim: Simulator, members: list[tuple[int, int]]) -> None:
        super().__init__(sim, members[0][0])
        self.members = members  # (element, row of its constraint torque)

    def __call__(self, t: float, y: Vector) -> float:
        return self.sim._breakaway_margin(t, y, self.members, self.e.one_way)


class Simulator:
    """Integrates a network from t = 0, segment by segment, and records outputs."""

    def __init__(
        self,
        net: Network,
        method: str = "LSODA",
        rtol: float = 1e-9,
        atol: float = 1e-9,
        max_step: float = np.inf,
        coupling: Coupling | None = None,
        track_work: bool = True,
    ) -> None:
        self.net = net
        self.coupling = coupling
        self.method = method
        self.rtol = rtol
        self.atol = atol
        self.max_step = max_step
        nf = len(net.friction)
        self.n = net.n
        # Work integrals (energy balance) are states only where they are wanted.
        self.nl = len(net.loads) if track_work else 0
        self.nf = nf
        self.nw = nf if track_work else 0
        self.nm = 1 if track_work else 0  # the meshes' dissipated energy
        self.t = 0.0
        w0 = np.array([s.w0 for s in net.shafts], dtype=float)
        phi0 = np.array([s.phi0 for s in net.shafts], dtype=float)
        w0 = net.project(w0, ())
        self.ih = 2 * self.n + self.nl + self.nw + self.nm
        h0 = coupling.y0() if coupling is not None else np.zeros(0)
        self.y = np.concatenate([w0, phi0, np.zeros(self.nl + self.nw + self.nm), h0])
        self._atol: float | Vector = atol
        if coupling is not None:
            self._atol = np.concatenate([np.full(self.ih, atol), coupling.atol()])
        self.modes: list[int] = []
        for e in net.friction:
            w_rel = e.w_rel(w0.tolist())
            if e.one_way:
                self.modes.append(FORWARD if w_rel > 0.0 else STUCK)
            else:
                self.modes.append(FORWARD if w_rel > 0.0 else BACKWARD if w_rel < 0.0 else STUCK)
        self.free = [False] * nf
        self.events: list[ModeEvent] = []
        self.stats = {"segments": 0, "rhs": 0, "events": 0, "steps": 0, "nfev": 0, "njev": 0}
        self._started = False
        self._changed = False

    def changed(self) -> None:
        """The model changed at the current time (a plant fault switched): the modes are
        made consistent again before the next run integrates on. A stuck element whose
        capacity fell below its torque starts that segment overloaded, where no root of its
        breakaway function is left to find."""
        self._changed = True

    # -- one configuration -------------------------------------------------------------
    def _split(self, y: Vector) -> tuple[Vector, Vector]:
        return y[: self.n], y[self.n : 2 * self.n]

    def _evaluate(
        self, t: float, y: Vector
    ) -> tuple[Vector, Vector, list[float], list[float], float, float]:
        """Accelerations, constraint torques and powers (loads, sliding elements, the power
        the meshes dissipate, what all of them dissipate into the oil) in the current mode
        configuration."""
        w, phi = self._split(y)
        cp = self.coupling
        if cp is not None:
            cp.prepare(t, w, y[self.ih :])
        F, p_l, p_f = self.net.forces(t, w, phi, self.modes, self.free)
        if cp is not None:
            cp.add_torques(t, w, y[self.ih :], F)
        sys = self.net.system(self.net.stuck_of(self.modes))
        p_mesh = p_oil = 0.0
        if self.net.lossy:
            # the losses at the lossless multipliers (gbtest.mechanics.mesh)
            nc = len(self.net.constraints)
            p_mesh, p_oil = self.net.add_mesh_losses(w, sys.B[:nc] @ F, F)
        p_oil += self.net.heat_into_oil(p_l, p_f)
        return sys.A @ F, sys.B @ F, p_l, p_f, p_mesh, p_oil

    def _rhs(self, t: float, y: Vector) -> Vector:
        self.stats["rhs"] += 1
        progress.tick(t)
        a, _, p_l, p_f, p_mesh, p_oil = self._evaluate(t, y)
        out = np.empty_like(y)
        n = self.n
        out[:n] = a
        out[n : 2 * n] = y[:n]
        if self.nl:
            out[2 * n : 2 * n + self.nl] = p_l
        if self.nw:
            out[2 * n + self.nl : 2 * n + self.nl + self.nw] = p_f
        if self.nm:
            out[self.ih - 1] = p_mesh
        if self.coupling is not None:
            self.coupling.rhs(t, y[:n], y[self.ih :], out[self.ih :], p_oil)
        return out

    def _jac(self, t: float, y: Vector) -> Vector:
        """Analytic Jacobian of the state derivative (work rows, which nothing reads, are 0)."""
        n = self.n
        w, phi = self._split(y)
        cp = self.coupling
        if cp is not None:
            cp.prepare(t, w, y[self.ih :])
        dFdw = np.zeros((n, n))
        dFdphi = np.zeros((n, n))
        for ld in self.net.loads:
            ld.add_jacobian(t, w, phi, dFdw, dFdphi)
        wl = w.tolist()
        for k, e in enumerate(self.net.friction):
            md = self.modes[k]
            if md == STUCK:
                continue
            idle = md == FREE or (self.free[k] and not e.one_way)
            # tau = ±cgeo·fn·mu(|w_rel|) + drag·w_rel: its slope by w_rel through the mu table
            w_rel = e.w_rel(wl)
            slope = film_drag(w_rel, e.drag, e.drag_max)[1]
            slope += 0.0 if idle else e.sliding_slope(t, w_rel, md)
            if slope == 0.0:
                continue
            for i, si in ((e.a, 1.0), (e.b, -1.0)):
                if i < 0:
                    continue
                dFdw[i, e.b] += si * slope
                if e.a >= 0:
                    dFdw[i, e.a] -= si * slope
        sys = self.net.system(self.net.stuck_of(self.modes))
        A = sys.A
        if self.net.lossy:
            # the losses are linear in the torques at the multipliers B·F (which member
            # takes them fixed): the accelerations are A·(I + M)·F
            F, _, _ = self.net.forces(t, w, phi, self.modes, self.free)
            if cp is not None:
                cp.add_torques(t, w, y[self.ih :], F)
            nc = len(self.net.constraints)
            A = A @ (np.eye(n) + self.net.mesh_loss_map(w, sys.B[:nc], F))
        J = np.zeros((len(y), len(y)))
        J[:n, :n] = A @ dFdw
        J[:n, n : 2 * n] = A @ dFdphi
        J[n : 2 * n, :n] = np.eye(n)
        if cp is not None:
            cp.jacobian(t, w, y[self.ih :], self.modes, J, A)
        return J

    def element_torques(self, t: float, y: Vector) -> tuple[Vector, Vector, Vector]:
        """Accelerations, the torque of every friction element (N·m, MSL sign) and of every
        fixed constraint (gears, planetary sets) in the current configuration."""
        w, _ = self._split(y)
        a, lam, _, _, _, _ = self._evaluate(t, y)
        nc = len(self.net.constraints)
        stuck = self.net.stuck_of(self.modes)
        tau = np.zeros(self.nf)
        wl = w.tolist()
        for k, e in enumerate(self.net.friction):
            if self.modes[k] == STUCK:
                tau[k] = lam[nc + stuck.index(k)]
            else:
                tau[k] = e.slip_torque(t, e.w_rel(wl), self.modes[k], self.free[k])
        return a, tau, lam[:nc]

    # -- events ------------------------------------------------------------------------
    def _breakaway_margin(
        self, t: float, y: Vector, members: list[tuple[int, int]], one_way: bool
    ) -> float:
        """How far the summed torque of these stuck elements (element, row of its
        constraint torque) is below their summed capacity (_Breakaway's function)."""
        lam = self._evaluate(t, y)[1]
        tau = sum(float(lam[row]) for _, row in members)
        cap = sum(self.net.friction[k].tau0_max(t, self.free[k]) for k, _ in members)
        return cap - tau if one_way else cap - abs(tau)

    def _state_events(self) -> list[StateEvent]:
        events: list[StateEvent] = []
        nc = len(self.net.constraints)
        stuck = self.net.stuck_of(self.modes)
        parallel: dict[tuple[int, int, bool], list[tuple[int, int]]] = {}
        for k, e in enumerate(self.net.friction):
            md = self.modes[k]
            if md in (FORWARD, BACKWARD) and not (self.free[k] and not e.one_way):
                events.append(_SlipCrossing(self, k, md))
            elif md == STUCK:
                parallel.setdefault((e.a, e.b, e.one_way), []).append((k, nc + stuck.index(k)))
        events += [_Breakaway(self, members) for members in parallel.values()]
        if self.coupling is not None:
            events += self.coupling.state_events(self)
        return events

    def _resolve(
        self,
        t: float,
        t_probe: float,
        triggered: Sequence[int],
        at_capacity: Sequence[int] = (),
    ) -> None:
        """Event iteration: make the modes consistent at time t. ``triggered``: the elements
        whose state event ended the segment; ``at_capacity``: the stuck elements whose
        breakaway event did (the root finder found their torque at their capacity)."""
        net = self.net
        before = list(self.modes)
        located = set(at_capacity)
        self._evaluate(t, self.y)  # the coupling's normal forces at this state
        self.free = [self._is_free(k, t_probe) for k in range(len(net.friction))]
        for k in triggered:
            if self.modes[k] in (FORWARD, BACKWARD):
                self.modes[k] = STUCK
        broke: set[int] = set()
        nc = len(net.constraints)
        for _ in range(MAX_ITERATIONS):
            for k, e in enumerate(net.friction):
                if e.one_way:
                    continue
                if self.free[k]:
                    self.modes[k] = FREE
                elif self.modes[k] == FREE:
                    w_rel = e.w_rel(self.y[: self.n].tolist())
                    self.modes[k] = engaging_mode(w_rel)
            stuck = net.stuck_of(self.modes)
            self.y[: self.n] = net.project(self.y[: self.n], stuck)
            a, lam, _, _, _, _ = self._evaluate(t, self.y)
            wl = self.y[: self.n].tolist()
            al = a.tolist()
            locks = []
            for k, e in enumerate(net.friction):
                md = self.modes[k]
                if md not in (FORWARD, BACKWARD) or k in broke:
                    continue
                if self.free[k] and not e.one_way:
                    continue
                w_rel, a_rel = e.w_rel(wl), e.w_rel(al)
                closing_fwd = w_rel < -W_ZERO or (w_rel <= W_ZERO and a_rel < 0.0)
                closing_bwd = w_rel > W_ZERO or (w_rel >= -W_ZERO and a_rel > 0.0)
                if closing_fwd if md == FORWARD else closing_bwd:
                    locks.append(k)
            if locks:
                for k in locks:
                    self.modes[k] = STUCK
                continue
            best: tuple[float, list[int], int] | None = None
            groups: dict[tuple[int, int, bool], list[int]] = {}
            for j, k in enumerate(stuck):  # parallel elements break away together
                e = net.friction[k]
                groups.setdefault((e.a, e.b, e.one_way), []).append(j)
            for (_, _, one_way), rows in groups.items():
                members = [stuck[j] for j in rows]
                tau = sum(float(lam[nc + j]) for j in rows)
                cap = sum(net.friction[k].tau0_max(t, self.free[k]) for k in members)
                limit = max(cap * (1.0 - BREAKAWAY_RTOL), TAU_ZERO)
                if located.intersection(members) and self.modes == before:
                    # Its breakaway event ended the segment and the configuration is still
                    # the one the root was found in: the crossing has happened (as a relation
                    # at its event in Modelica), however far short of the capacity the root
                    # finder stopped in torque. Tested against the margin instead, the
                    # element stays stuck, and the next segment finds the same root at once.
                    limit = TAU_ZERO
                if one_way:
                    over = tau > limit
                    direction = FORWARD
                else:
                    over = abs(tau) > limit
                    direction = FORWARD if tau > 0.0 else BACKWARD
                if over and not broke.intersection(members):
                    ratio = abs(tau) / cap if cap > 0.0 else np.inf
                    if best is None or ratio > best[0]:
                        best = (ratio, members, direction)
            if best is None:
                break
            # An element that broke away stays sliding through this iteration (the MSL
            # startForward/startBackward hysteresis), so the iteration ends.
            for k in best[1]:
                self.modes[k] = best[2]
                broke.add(k)
        else:
            raise SimulationError(f"{net.file}: the friction modes did not settle at t = {t:.6f} s")
        for k, e in enumerate(net.friction):
            if self.modes[k] != before[k]:
                self.events.append(ModeEvent(t, e.name, before[k], self.modes[k]))
        self.stats["events"] += 1

    def _is_free(self, k: int, t_probe: float) -> bool:
        if self.coupling is not None:
            held = self.coupling.is_free(k)
            if held is not None:
                return held
        return self.net.friction[k].fn(t_probe) <= 0.0

    def _time_events(self, t0: float, t1: float) -> list[float]:
        times: set[float] = {t1}
        if self.coupling is not None:
            times.update(self.coupling.time_events(t0, t1))
        for sig in self.net.meta.get("signals", []):
            times.update(sig.discontinuities(t0, t1))
        for e in self.net.friction:
            times.update(e.f_normalized.discontinuities(t0, t1))
            times.update(e.f_normalized.zero_crossings(t0, t1))
        return sorted(x for x in times if t0 < x <= t1)

    # -- main loop ---------------------------------------------------------------------
    def run(self, t_end: float, t_eval: Vector | None = None, dt_out: float = 1e-3) -> Result:
        if t_eval is None:
            t_eval = np.linspace(0.0, t_end, round(t_end / dt_out) + 1)
        t_eval = np.asarray(t_eval, dtype=float)
        rows: list[tuple[float, Vector, list[int], list[bool]]] = []
        breaks = self._time_events(self.t, t_end)
        if not self._started:
            # The initial modes are the start of the record, not changes.
            self._resolve(self.t, 0.5 * (self.t + breaks[0]), ())
            self.events.clear()
            self._started = True
        elif self._changed:
            self._resolve(self.t, 0.5 * (self.t + breaks[0]), ())
        self._changed = False
        out_i = int(np.searchsorted(t_eval, self.t, side="left"))
        same_instant, last_t = 0, -np.inf
        while self.t < t_end:
            t_next = next(x for x in breaks if x > self.t)
            events = self._state_events()
            sol = scipy.integrate.solve_ivp(
                self._rhs,
                (self.t, t_next),
                self.y,
                method=solver(self.method),
                rtol=self.rtol,
                atol=self._atol,
                max_step=self.max_step,
                events=events or None,
                dense_output=True,
                **({"jac": self._jac} if self.method in IMPLICIT else {}),
            )
            if sol.status < 0:
                raise SimulationError(f"{self.net.file}: integration failed: {sol.message}")
            self.stats["segments"] += 1
            self.stats["steps"] += len(sol.t) - 1
            self.stats["nfev"] += int(sol.nfev)
            self.stats["njev"] += int(sol.njev)
            t_stop = float(sol.t[-1])
            out_i = self._sample(sol.sol, t_eval, out_i, t_stop, rows)
            self.y = np.asarray(sol.y[:, -1], dtype=float).copy()
            self.t = t_stop
            triggered: list[int] = []
            at_capacity: list[int] = []
            if sol.status == 1:
                for fnc, te in zip(events, sol.t_events, strict=True):
                    if len(te) and abs(float(te[-1]) - t_stop) <= 1e-12 * max(1.0, t_stop):
                        k = fnc.trigger()
                        if k is not None:
                            triggered.append(k)
                        if isinstance(fnc, _Breakaway):
                            at_capacity += [k for k, _ in fnc.members]
            same_instant = same_instant + 1 if self.t - last_t < 1e-12 else 0
            last_t = self.t
            if same_instant > MAX_EVENTS_AT_ONE_INSTANT:
                names = [self.net.friction[k].name for k in triggered]
                raise SimulationError(
                    f"{self.net.file}: friction chatters at t = {self.t:.6f} s ({', '.join(names)})"
                )
            if self.t < t_end:
                t_following = next(x for x in breaks if x > self.t)
                self._resolve(self.t, 0.5 * (self.t + t_following), triggered, at_capacity)
        if out_i < len(t_eval) and t_eval[out_i] <= self.t + 1e-12:
            rows.append((float(t_eval[out_i]), self.y.copy(), list(self.modes), list(self.free)))
        return self._result(rows)

    def _sample(
        self,
        dense: Any,  # the segment's OdeSolution
        t_eval: Vector,
        out_i: int,
        t_stop: float,
        rows: list[tuple[float, Vector, list[int], list[bool]]],
    ) -> int:
        """Record the output instants from t_eval[out_i] on that the segment ending at t_stop
        covers (before it; the next segment records t_stop); the next instant's index."""
        while out_i < len(t_eval) and t_eval[out_i] < t_stop:
            ts = float(t_eval[out_i])
            rows.append((ts, dense(ts), list(self.modes), list(self.free)))
            out_i += 1
        return out_i

    def _result(self, rows: list[tuple[float, Vector, list[int], list[bool]]]) -> Result:
        n, nl = self.n, self.nl
        saved_modes, saved_free = self.modes, self.free
        N = len(rows)
        t = np.empty(N)
        Y = np.empty((N, len(self.y)))
        A = np.empty((N, n))
        modes = np.empty((N, self.nf), dtype=int)
        tau = np.empty((N, self.nf))
        lam = np.empty((N, len(self.net.constraints)))
        for i, (ts, y, md, fr) in enumerate(rows):
            self.modes, self.free = md, fr
            t[i], Y[i] = ts, y
            A[i], tau[i], lam[i] = self.element_torques(ts, y)
            modes[i] = md
        self.modes, self.free = saved_modes, saved_free
        return Result(
            network=self.net,
            t=t,
            w=Y[:, :n],
            phi=Y[:, n : 2 * n],
            a=A,
            modes=modes,
            tau=tau,
            constraint_torques=lam,
            work_loads=Y[:, 2 * n : 2 * n + nl],
            work_friction=Y[:, 2 * n + nl : 2 * n + nl + self.nw],
            work_mesh=Y[:, self.ih - 1] if self.nm else np.zeros(N),
            extra=Y[:, self.ih :],
            events=list(self.events),
            stats=dict(self.stats),
        )


def simulate(
    net: Network,
    t_end: float,
    t_eval: Vector | None = None,
    dt_out: float = 1e-3,
    **solver: Any,  # the Simulator's keyword options, passed through
) -> Result:
    """Simulate ``net`` from t = 0 to ``t_end`` (s); outputs on ``t_eval`` or every ``dt_out``."""
    return Simulator(net, **solver).run(t_end, t_eval=t_eval, dt_out=dt_out)
