"""The acausal reference: lumped oil volumes at every node, scipy solve_ivp (BDF by default),
events at stick/slip and pack contact."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import ClassVar

import numpy as np

from gbtest.errors import InputError
from gbtest.hydraulics.acausal import AcausalHydraulics, NormalForce
from gbtest.hydraulics.actuation import Actuation
from gbtest.hydraulics.circuit import Mv, check_against
from gbtest.mechanics.friction import FrictionElement
from gbtest.mechanics.initial import RollingStart
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.simulate import Result
from gbtest.parameters import Parameters
from gbtest.plant.acausal_jit import CompiledSimulator, acausal_simulator
from gbtest.plant.base import (
    OIL_TEMP_C,
    SETTLE_S,
    SWITCH_TOL,
    Outputs,
    Plant,
    mech_trace,
    plant_inputs,
    start_modes,
)
from gbtest.plant.faults import FaultSchedule, relock_mode, set_fault_state
from gbtest.signals import Held, InputRef, Signal
from gbtest.trace import Trace

METHOD, RTOL, ATOL = "BDF", 1e-6, 1e-6


class AcausalPlant(Plant):
    """The reference: lumped volumes at every node, scipy solve_ivp (BDF by default)."""

    model = "acausal"
    OPTIONS: ClassVar[Mapping[str, float | str]] = {"method": METHOD, "rtol": RTOL, "atol": ATOL}

    def __init__(
        self,
        circuit: str | Path,
        inputs: Mapping[str, Signal],
        source: str = "<inputs>",
        closed_loop: bool = False,
        parameters: Parameters | None = None,
        oil_temp_c: float = OIL_TEMP_C,
        method: str = METHOD,
        rtol: float = RTOL,
        atol: float = ATOL,
    ) -> None:
        super().__init__(circuit, inputs, source, closed_loop, parameters, oil_temp_c)
        self.h = 1e-3  # output interval in the closed loop
        if closed_loop:
            # Every input is set from outside as the run goes on.
            self.held = {k: Held(sig.value(0.0)) for k, sig in self.signals.items()}
            for name in plant_inputs(self.circuit):
                self.held.setdefault(name, Held(0.0))
            self.signals = dict(self.held)
        self._results: list[Result] = []
        # The pack forces drive the elements through their f/<element> inputs.
        self.forces = {c.element: NormalForce(1.0) for c in self.circuit.cylinders}
        net_inputs: dict[str, Signal] = dict(self.signals)
        net_inputs.update({f"f/{k}": f for k, f in self.forces.items()})
        self.net = load_network(self.circuit.mechanics, net_inputs, self.parameters)
        check_against(self.circuit, self.net)
        self._oil_setup()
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
        self.hyd = AcausalHydraulics(self.circuit, self.net, self.forces, self.act, oil_temp_c)
        self.sim = acausal_simulator(self.net, self.hyd, method, rtol, atol)
        self._columns = self._output_columns()

    @property
    def time(self) -> float:
        return self.sim.t

    def warm_up(self) -> None:
        if isinstance(self.sim, CompiledSimulator):
            self.sim.warm_up()

    def _run_schedule(self, t_end: float, schedule: FaultSchedule, dt_out: float) -> Trace:
        # Each switch ends an integration segment: the solver restarts on the changed model.
        t0 = time.perf_counter()
        grid = np.linspace(0.0, t_end, round(t_end / dt_out) + 1)  # as Simulator.run's own
        results: list[Result] = []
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
        comp, relocked = set_fault_state(self.circuit, self.net, kind, target, value)
        if isinstance(self.sim, CompiledSimulator):
            self.sim.repack()  # the compiled evaluation reads the components as packed
        # The right-hand side reads the EDS, cylinder and pump fields as they are; a shift
        # valve's stuck spool and a friction element change the model at this instant.
        if isinstance(comp, Mv):
            self.act.stick_mv(comp.name, self.sim.t, comp.stuck)
        elif isinstance(comp, FrictionElement):
            k = self.net.friction.index(comp)
            if relocked:
                self.sim.modes[k] = relock_mode(comp, self.sim.y[: self.net.n])
            # capacities changed: the modes are resolved again where the next segment starts
            self.sim.changed()

    def _start(self, rs: RollingStart) -> None:
        n = self.net.n
        self.sim.y[:n] = rs.w
        self.sim.y[n : 2 * n] = rs.phi
        self.sim.modes = start_modes(self.net, rs).tolist()

    def _pressure(self, node: str) -> float:
        return float(self.sim.y[self.sim.ih + self.hyd.node_ix[node]])

    def _settle(self, rs: RollingStart, values: dict[str, float]) -> None:
        for name, v in values.items():
            self.held[name].start_at(v)
        self.sim.y[self.sim.ih :] = self.hyd.settled(rs.w, SETTLE_S, rtol=self.sim.rtol)

    def _piston(self, c: int) -> float:
        return float(self.sim.y[self.sim.ih + self.hyd.ix0 + c])

    # -- closed loop (the plant advances between controller instants) ---------------------
    def _speeds(self) -> np.ndarray:
        return np.asarray(self.sim.y[: self.net.n])

    @property
    def recorded_steps(self) -> int:
        return sum(len(r.t) for r in self._results)

    def _advance(self, t_end: float, values: Mapping[str, float]) -> Outputs:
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
        # a fault switch before t_end ends a segment (the solver restarts on the changed
        # model), as in an open-loop run
        while self._pending and self._pending[0][0] < t_end - SWITCH_TOL:
            t_switch, kind, target, value = self._pending.pop(0)
            self._record(self.sim.run(t_switch, t_eval=grid[grid > self.sim.t + 1e-9]))
            self.set_fault(kind, target, value)
        res = self._record(self.sim.run(t_end, t_eval=grid[grid > self.sim.t + 1e-9]))
        assert res.extra is not None
        return Outputs(np.concatenate((res.w[-1], res.extra[-1])), self._columns)

    def _record(self, res: Result) -> Result:
        self._results.append(res)
        self.stats.update(res.stats)
        return res

    def _output_columns(self) -> dict[str, int]:
        """Where each output is in a row of the speeds followed by the hydraulic state."""
        n, hyd = self.net.n, self.hyd
        cols = {f"w/{name}": i for name, i in self.net.index.items()}
        cols |= {f"p/{name.replace('cyl/', '')}": n + i for i, name in enumerate(hyd.nodes)}
        cols |= {f"x/{cyl.name}": n + hyd.ix0 + c for c, cyl in enumerate(hyd.cyl)}
        cols["T/oil"] = n + hyd.it
        return cols

    def trace(self) -> Trace:
        if not self._results:
            return {"t": np.zeros(0)}
        return self._trace_of(_joined(self._results))

    def _trace_of(self, res: Result) -> Trace:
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
        tr["T/oil"] = H[:, hyd.it]
        mech_trace(tr, net, res.w, res.a, res.modes, res.tau, res.constraint_torques)
        # the inputs held over the step that ends at each output instant, as the causal model
        # records them: a command given at an instant shows from the next one on (and a live
        # view reading the trace as the run goes sees the rows the finished trace has)
        tr.update(self._input_trace(np.nextafter(res.t, -np.inf), self.act))
        return tr


def _joined(rs: list[Result]) -> Result:
    """Consecutive simulator results as one (events and statistics of the last)."""
    if len(rs) == 1:
        return rs[0]

    def cat(key: str) -> np.ndarray:
        return np.concatenate([getattr(r, key) for r in rs])

    return replace(
        rs[-1], t=cat("t"), w=cat("w"), phi=cat("phi"), a=cat("a"), modes=cat("modes"),
        tau=cat("tau"), constraint_torques=cat("constraint_torques"),
        work_loads=cat("work_loads"), work_friction=cat("work_friction"),
        work_mesh=cat("work_mesh"), extra=cat("extra"),
    )  # fmt: skip
