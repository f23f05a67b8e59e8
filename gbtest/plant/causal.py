"""The real-time model: fixed causality, fixed step (1 ms by default), one compiled step
(``gbtest.plant.causal_kernel``) over arrays packed from the circuit and network
(``gbtest.plant.causal_pack``)."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import ClassVar

import numpy as np

from gbtest.errors import InputError, SimulationError
from gbtest.hydraulics.actuation import Actuation
from gbtest.hydraulics.circuit import check_against
from gbtest.hydraulics.thermal import set_oil_temperature
from gbtest.mechanics.friction import FrictionElement
from gbtest.mechanics.initial import RollingStart
from gbtest.mechanics.loader import load_network
from gbtest.parameters import Parameters
from gbtest.plant.base import (
    OIL_TEMP_C,
    SETTLE_S,
    SWITCH_TOL,
    Outputs,
    Plant,
    mech_trace,
    start_modes,
)
from gbtest.plant.causal_kernel import kernel_for
from gbtest.plant.causal_layout import (
    CYLS_IDLE,
    CYLS_PREV,
    CYLS_WIDTH,
    INPUT_COLUMNS,
    MVS_WIDTH,
    OIL_APPLIED,
    OIL_WIDTH,
    OUT_T,
    STATUS_DIVERGED,
    STATUS_FOREIGN,
    STATUS_UNSETTLED,
    STATUS_WIDTH,
)
from gbtest.plant.causal_pack import (
    drivetrain_outputs,
    initial_modes,
    mv_settled,
    output_columns,
    pack,
    sample_inputs,
)
from gbtest.plant.faults import FaultSchedule, relock_mode, set_fault_state
from gbtest.plant.flat import flatten
from gbtest.signals import Constant, Signal
from gbtest.trace import Trace

STEP = 1e-3  # s


class CausalPlant(Plant):
    """The real-time model: fixed causality, fixed step (1 ms by default), compiled step."""

    model = "causal"
    OPTIONS: ClassVar[Mapping[str, float | str]] = {"step": STEP}
    realtime = True

    def __init__(
        self,
        circuit: str | Path,
        inputs: Mapping[str, Signal],
        source: str = "<inputs>",
        closed_loop: bool = False,
        parameters: Parameters | None = None,
        oil_temp_c: float = OIL_TEMP_C,
        step: float = STEP,
    ) -> None:
        super().__init__(circuit, inputs, source, closed_loop, parameters, oil_temp_c)
        self.h = step
        self.net = load_network(self.circuit.mechanics, dict(self.signals), self.parameters)
        check_against(self.circuit, self.net)
        self._oil_setup()
        self.act = Actuation(self.circuit, self.signals)
        self.packed = pk = pack(self.circuit, self.net, step)
        self._run_steps = kernel_for(pk.structure)  # compiled for this gearbox
        self.step_index = 0  # steps taken: time is step_index * h, exactly, across runs
        w = self.net.project(np.array([s.w0 for s in self.net.shafts], dtype=float), ())
        xcyl = [-c.spring_preload / (c.spring_rate + c.pack_stiffness)
                for c in self.circuit.cylinders]  # fmt: skip
        ncyl = len(self.circuit.cylinders)
        mv_s = np.zeros((len(self.circuit.routing.mvs), MVS_WIDTH))
        for j, name in enumerate(self.circuit.routing.mvs):
            # settled at the initial command
            mv_s[j] = mv_settled(self.signals.get(f"mv/{name}", Constant(0.0)).value(0.0))
        cyl_s = np.zeros((ncyl, CYLS_WIDTH))
        cyl_s[:, CYLS_PREV] = math.nan
        # in L.STATE_ARRAYS' order, as views into the buffers the kernel takes (plant.flat):
        # written in place only, never replaced
        state = flatten([
            w, np.array([s.phi0 for s in self.net.shafts], dtype=float),
            initial_modes(self.net, w), np.array(xcyl, dtype=float).reshape(ncyl),
            np.zeros(len(self.circuit.eds)), np.zeros(len(pk.nodes)), np.zeros(ncyl), mv_s,
            # °C: the temperature the kernel integrates, and the one the packed parameters
            # that depend on it are set for (causal_kernel._follow_oil)
            np.full(OIL_WIDTH, oil_temp_c), cyl_s,
        ])  # fmt: skip
        (self.w, self.phi, self.modes, self.xcyl, self.pcmd, self.pnode, self.pcyl, self.mv_s,
         self.oil, self.cyl_s) = state.views  # fmt: skip
        table = np.vstack([state.table, pk.ops.table, pk.model.table])
        # the kernel's buffers (kernel_for), from its fstate to its table
        self._buffers = (state.floats, state.ints, pk.ops.floats, pk.model.floats,
                         pk.model.ints, table)  # fmt: skip
        names = [*INPUT_COLUMNS, *(f"i/{e.name}" for e in self.circuit.eds)]
        names += [f"mv/{name}" for name in self.circuit.routing.mvs]
        self.column = {name: j for j, name in enumerate(names)}
        self.held = np.array(
            [self.signals[k].value(0.0) if k in self.signals else 0.0 for k in names]
        )
        self.out_col, self.nout = output_columns(self.packed)
        self._status = np.zeros(STATUS_WIDTH, dtype=np.int64)  # what the kernel reports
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

    @property
    def buffers(self) -> tuple[np.ndarray, ...]:
        """The state, the mode operators, the packed model and their table, as the kernel
        takes them (from its ``fstate`` to its ``table``)."""
        return self._buffers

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
        pk = self.packed
        nsteps = inputs.shape[0]
        if out is None:
            out = np.zeros((nsteps // stride, self.nout))
        status = self._status
        status[STATUS_UNSETTLED] = status[STATUS_DIVERGED] = 0
        self._run_steps(
            nsteps, self.h, self.step_index, *self._buffers, inputs, pk.pl2, out, stride, phase,
            status, frozen,
        )  # fmt: skip
        if status[STATUS_FOREIGN]:  # a kernel compiled for another gearbox: it stepped nothing
            status[STATUS_FOREIGN] = 0
            raise SimulationError(f"{self.net.file}: the causal kernel is not this gearbox's")
        self.step_index += nsteps
        if status[STATUS_UNSETTLED]:
            raise SimulationError(
                f"{self.net.file}: the friction modes did not settle in "
                f"{status[STATUS_UNSETTLED]} steps"
            )
        if status[STATUS_DIVERGED]:
            raise SimulationError(
                f"{self.source}: the causal plant diverged by t = {self.time:.3f} s (a speed "
                "or pressure is no longer finite)"
            )
        return out

    def warm_up(self) -> None:
        """Load the compiled step now (a zero-step call), not inside a paced loop."""
        self._kernel(np.zeros((0, len(self.column))), 1)

    @property
    def time(self) -> float:
        return self.step_index * self.h

    def _switch_time(self, t: float) -> float:
        """A fault switch happens on the step nearest the instant asked for."""
        return round(t / self.h) * self.h

    def _run_schedule(self, t_end: float, schedule: FaultSchedule, dt_out: float) -> Trace:
        """Open loop: the inputs are the signals given at construction; the run is stepped in
        pieces between the fault switches, each on the step nearest its instant (chunked runs
        are bit-identical to one run)."""
        h, k0 = self.h, self.step_index
        nsteps, stride = self._steps(t_end, dt_out)
        cuts = [round(t / h) - k0 for t, *_ in schedule]
        ts = h * (k0 + np.arange(nsteps))
        t0 = time.perf_counter()
        inputs = sample_inputs(self.act, self.signals, ts)
        t1 = time.perf_counter()
        out = np.empty((nsteps // stride, self.nout))  # the kernel writes every row whole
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
        comp, relocked = set_fault_state(self.circuit, self.net, kind, target, value)
        # the component's row at the temperature the kernel has set the others for
        set_oil_temperature(self.circuit, self.net, float(self.oil[OIL_APPLIED]))
        if self.packed.repack(comp):
            self.cyl_s[:, CYLS_IDLE] = 0.0  # every cylinder updated again
        if relocked:
            assert isinstance(comp, FrictionElement)
            k = self.net.friction.index(comp)
            self.modes[k] = relock_mode(comp, self.w)
            # locked, it joins the constraints at once (the kernel projects only when a
            # mode changes inside a step)
            self.w[:] = self.net.project(self.w, self.net.stuck_of(self.modes.tolist()))

    def _start(self, rs: RollingStart) -> None:
        self.w[:] = rs.w
        self.phi[:] = rs.phi
        self.modes[:] = start_modes(self.net, rs)

    def _pressure(self, node: str) -> float:
        return float(self.pnode[self.packed.nodes.index(node)])

    def _settle(self, rs: RollingStart, values: dict[str, float]) -> None:
        for name, v in values.items():
            self.held[self.column[name]] = v
        for j, name in enumerate(self.circuit.routing.mvs):
            self.mv_s[j] = mv_settled(self.held[self.column[f"mv/{name}"]])  # at the first command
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

    def _speeds(self) -> np.ndarray:
        return self.w

    def _advance(self, t_end: float, values: Mapping[str, float]) -> Outputs:
        """The output rows are kept (``trace()`` assembles them); the newest is the outputs,
        not copied."""
        end = round(t_end / self.h)
        if end < 1 or abs(end * self.h - t_end) > 1e-9 * max(1.0, t_end):
            self._steps(t_end, self.h)  # raises: the step does not divide it
        nsteps = end - self.step_index
        held, column = self.held, self.column
        for name, v in values.items():
            held[column[name]] = v
        i0 = self._filled
        if i0 + nsteps > len(self._out_buf):
            self.reserve(2.0 * max(t_end, 1.0))
        inputs = self._in_buf[i0 : i0 + nsteps]
        inputs[:] = self.held
        out = self._out_buf[i0 : i0 + nsteps]
        if self._pending and self._pending[0][0] < t_end - SWITCH_TOL:
            a = self._steps_to_switches(inputs, out)
            self._kernel(inputs[a:], 1, out[a:])
        else:
            self._kernel(inputs, 1, out)
        self._filled = i0 + nsteps
        return Outputs(out[-1], self.out_col)

    def _steps_to_switches(self, inputs: np.ndarray, out: np.ndarray) -> int:
        """The steps of an advance up to each scheduled fault switch inside it, then the
        switch (chunked runs are bit-identical to one run); the steps taken."""
        a, k0 = 0, self.step_index
        while self._pending:
            b = round(self._pending[0][0] / self.h) - k0
            if b >= len(inputs):
                break
            if b > a:
                self._kernel(inputs[a:b], 1, out[a:b])
                a = b
            _, kind, target, value = self._pending.pop(0)
            self.set_fault(kind, target, value)
        return a

    def trace(self) -> Trace:
        return self.trace_from(0)

    def trace_from(self, row: int) -> Trace:
        """Views of the record, not copies: a filled row is never written again (an advance
        writes the rows after it; ``reserve`` moves the record to new arrays), and a copy
        cost more than a tenth of a closed-loop run (3.7 MB of fresh pages after 6 s). Read
        only, so that no reader changes the plant's record."""
        n = self._filled
        out, held = self._out_buf[row:n], self._in_buf[row:n]
        out.flags.writeable = held.flags.writeable = False
        return self._trace(out, held)

    def _trace(self, out: np.ndarray, held_inputs: np.ndarray) -> Trace:
        tr: Trace = {"t": out[:, OUT_T]}
        for name, col in self.out_col.items():
            tr[name] = out[:, col]
        w, a, modes, tau, lam, gear = drivetrain_outputs(self.packed, out)
        mech_trace(tr, self.net, w, a, modes, tau, lam, gear)
        # The inputs held over each step, recorded at the step's end (the output instant).
        held = {name: held_inputs[: len(tr["t"]), j] for name, j in self.column.items()}
        held |= {k: v for k, v in tr.items() if k.startswith("pos/")}
        tr.update(self._input_trace(tr["t"], self.act, held))
        return tr
