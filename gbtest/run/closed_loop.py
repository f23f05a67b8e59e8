"""The closed loop over CAN, its scheduling: plant at 1 kHz, controller at 100 Hz, in
lock-step on simulated time (deterministic, as fast as possible) or paced to the wall clock;
the power-on of a rolling start; watching that the controller answers.

Each 10 ms: the I/O unit (``gbtest.run.io_unit``) sends the frames that are due, encoded from
the plant's newest outputs (timestamps are simulated time); the controller runs its cycle on
what it received and answers with its actuator frames; the I/O unit decodes them into the
plant's inputs for the next 10 ms. The plant makes its fault switches itself, on its step.
"""

from __future__ import annotations

import contextlib
import itertools
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import can
import numpy as np

from gbtest import progress
from gbtest.can.actuators import load_actuators
from gbtest.can.bus import LOCK_STEP, BusSpec, BusUnavailable, Port, open_port
from gbtest.can.dbc import load_codec
from gbtest.can.faultbus import FaultBus
from gbtest.can.record import RecordingPort
from gbtest.egs.calibration import check_controller, load_calibration
from gbtest.egs.node import VirtualEgs
from gbtest.errors import InputError
from gbtest.faults.catalogue import FaultInstance
from gbtest.faults.effects import Injection
from gbtest.mechanics.initial import InitialState
from gbtest.parameters import Parameters
from gbtest.plant.base import Plant
from gbtest.plant.models import make_plant
from gbtest.run import realtime
from gbtest.run.io_unit import FramePort, IoBus, IoUnit
from gbtest.run.realtime import Applied, RtSettings, collector_off
from gbtest.run.start import rolling
from gbtest.scenario.model import MANUAL_GEAR
from gbtest.schema import Doc
from gbtest.signals import Signal
from gbtest.trace import Trace

_channels = itertools.count()
POWER_ON_S = 0.3  # s of wall time another controller node gets to answer the initial state
GRACE_S = 2.0  # s for an external controller to start answering
IDLE_MIN_S = 3e-4  # s of slack before a deadline worth handing to a live view
SPIN_S = 1.5e-4  # s before a deadline a SCHED_FIFO loop stops sleeping and spins


class HarnessPort(FramePort, Protocol):
    """The harness's side of the bus: a port, recorded, perhaps wrapped for CAN faults."""

    @property
    def threaded(self) -> bool: ...  # read by a thread (False: polled in place)

    def shutdown(self) -> None: ...


@dataclass
class LoopOptions:
    calibration: Doc = field(default_factory=dict)  # overrides by table
    faults: list[FaultInstance] = field(default_factory=list)
    seed: int = 0  # for the faults that draw random numbers
    oil_temp_c: float = 80.0  # °C: the plant's oil at the start (GBX_SENSORS reports the plant's)
    initial: InitialState | None = None  # a rolling start (None: at rest)
    parameters: Parameters = field(default_factory=Parameters)  # of the circuit and network
    plant: dict[str, float | str] = field(default_factory=dict)  # the model's own options
    rt: RtSettings = field(default_factory=RtSettings)  # a paced run's real-time settings


class ControllerSilent(BusUnavailable):
    """The controller stopped answering; the trace recorded so far is kept, and the frames
    (``can_messages``, at simulated time from the epoch time ``can_start``) for its CAN log."""

    def __init__(self, message: str, trace: Trace) -> None:
        super().__init__(message)
        self.trace = trace
        self.can_messages: list[can.Message] = []
        self.can_start = 0.0


@dataclass
class Timing:
    """Real-time statistics of a paced run (ms), in buffers sized before the clock starts so
    that recording them allocates nothing on the clock."""

    steps: int = 0
    deadline_misses: int = 0
    step_s: float = 1e-3  # the plant's step
    lateness_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    step_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    steal_ms: float | None = None  # what the hypervisor took from the loop's CPU meanwhile

    def reserve(self, n: int) -> None:
        self.lateness_ms = np.full(n, 0.0)  # touched now, not on the clock
        self.step_ms = np.full(n, 0.0)

    def summary(self) -> dict[str, float | None]:
        n = self.steps
        late = self.lateness_ms[:n] if n else np.zeros(1)
        step = self.step_ms[:n] if n else np.zeros(1)
        return {
            "steps": self.steps,
            "deadline_miss_pct": 100.0 * self.deadline_misses / max(self.steps, 1),
            "p50_lateness_ms": float(np.percentile(late, 50)),
            "p99_lateness_ms": float(np.percentile(late, 99)),
            "max_lateness_ms": float(late.max()),
            # the longest stall's step, in s of the run (what the scenario was doing then)
            "max_lateness_at_s": float(np.argmax(late)) * self.step_s,
            "p99_step_ms": float(np.percentile(step, 99)),
            # a virtual machine's host took this much of the loop's CPU during the run: the
            # stalls no setting of the guest can prevent (None: not known here)
            "steal_ms": self.steal_ms,
        }


class ClosedLoop:
    """A plant, a gearbox controller and the rest bus on one CAN bus.

    ``controller = "virtual"``: gbtest's EGS in this process, on the virtual bus;
    ``"hardware"``: whatever answers on ``bus`` (a real EGS, or ``gbtest egs`` in another
    process), in real time."""

    def __init__(
        self,
        circuit: str | Path,
        inputs: Mapping[str, Signal],
        options: LoopOptions | None = None,
        source: str = "<inputs>",
        controller: str = "virtual",
        bus: BusSpec | None = None,
        model: str = "causal",
    ) -> None:
        self.opts = options or LoopOptions()
        # the manual-gate gear is for the controller only: the valve body sees D
        plant_in = {k: v for k, v in inputs.items() if k != MANUAL_GEAR}
        # The reference advances between controller instants too, in lock-step only.
        self.plant: Plant = make_plant(
            model, circuit, plant_in, source, closed_loop=True, parameters=self.opts.parameters,
            options=self.opts.plant, oil_temp_c=self.opts.oil_temp_c,
        )  # fmt: skip
        # the gearbox's controller files, named by its circuit
        circ = self.plant.circuit
        self.actuators = load_actuators(circ.actuators)
        self.codec = load_codec(self.actuators.dbc)
        self.cal = load_calibration(circ.calibration, self.opts.calibration)
        check_controller(self.cal, self.actuators, [e.name for e in circ.eds])
        self.inject = Injection(self.opts.faults, self.opts.seed)
        floor = {k: lo for k, (lo, _) in self.codec.frame("GBX_SENSORS").limits.items()}
        self.io = IoBus(
            IoUnit(circ, self.inject, floor, self.actuators),
            self.codec,
            self.plant.net,
            inputs,
            self.opts.oil_temp_c,
        )
        # the plant faults due at t = 0 act from the start (of a rolling start too)
        self.plant.schedule_faults(self.inject.plant_schedule())
        # buses last: nothing below may fail and leave them open
        self.controller = controller
        self.egs: VirtualEgs | None = None
        self.port: Port  # the harness's bus itself, under the wrappers below
        if controller == "virtual":
            # gbtest's in-process bus, which passes each frame without copying it (a
            # ``virtual:`` bus given here is python-can's own, which copies)
            spec = bus or BusSpec(LOCK_STEP, f"gbtest-loop-{next(_channels)}")
            self.port = open_port(spec)
            self.egs = VirtualEgs(open_port(spec), self.codec, self.cal, self.actuators)
        else:
            if bus is None:
                raise InputError(
                    source, "--bus", "a hardware controller needs --bus INTERFACE:CHANNEL"
                )
            self.port = open_port(bus)
        self.harness_bus: HarnessPort = self.port  # or the wrappers around it
        self.bus_name = str(bus) if bus else "virtual"
        # what is on the harness's side of the bus, after the CAN faults: the run's CAN log
        self.recorder = RecordingPort(self.harness_bus)
        self.harness_bus = self.recorder
        self.fault_bus: FaultBus | None = None
        if self.inject.of("bus"):
            # CAN faults act on what the controller receives: wrap the harness's side
            self.fault_bus = FaultBus(
                self.harness_bus, self.codec, self.inject.of("bus"), self.inject.rng
            )
            self.harness_bus = self.fault_bus
        self._last_answer = -1.0  # wall time of the controller's last actuator frame
        self.source = source
        self.timing = Timing()
        self.rt: Applied | None = None  # what a paced run got of its real-time settings

    def close(self) -> None:
        self.harness_bus.shutdown()
        if self.egs is not None:
            self.egs.bus.shutdown()

    def _cycle(self, k: int, now: float) -> dict[str, float]:
        """One controller cycle: the I/O unit's frames out, the controller's answer in."""
        self.io.send(self.harness_bus, k, now, self.plant.outputs)
        if self.egs is not None:
            self.egs.cycle(now)
        values = self.io.receive(self.harness_bus, now)
        if self.io.answered:
            self._last_answer = time.perf_counter()
        return values

    def _power_on(self) -> dict[str, float]:
        """A rolling start: the controller's first answer to the plant's initial state (the
        rest bus at t = 0, for a few cycles when the controller is another node), under which
        the plant's hydraulics settle (under the plant faults due at t = 0)."""
        state = self.opts.initial
        assert state is not None
        values = rolling(
            self.plant, state, self.opts.faults, self.source, self._first_answer,
            "the controller's first commands",
        )  # fmt: skip
        return dict(values or {})

    def _first_answer(self) -> dict[str, float]:
        """The controller's answer to the rest bus at t = 0. Another node may still be
        waking up (up to the grace time) and may answer first to older frames: it gets
        POWER_ON_S of the rolling state after its first answer."""
        values = self._cycle(0, 0.0)
        if self.egs is not None:
            return values
        start = time.perf_counter()
        while self._last_answer < 0.0:
            if time.perf_counter() - start > GRACE_S:
                raise ControllerSilent(
                    f"bus {self.bus_name}: the controller did not answer within "
                    f"{GRACE_S:g} s of power-on",
                    {},
                )
            time.sleep(self.cal.cycle_s)
            values |= self._cycle(0, 0.0)
        deadline = time.perf_counter() + POWER_ON_S
        while time.perf_counter() < deadline:
            time.sleep(self.cal.cycle_s)
            values |= self._cycle(0, 0.0)
        return values

    def adaptation(self) -> dict[str, object] | None:
        """The virtual EGS's fill adaptation after the run (None: another controller, or a
        calibration without one)."""
        if self.egs is None or self.egs.ctrl.adaptation is None:
            return None
        a = self.egs.ctrl.adaptation
        return {"fast_fill_s": a.fast_fill_s, "changes": self.egs.ctrl.adapted}

    def run(self, duration: float, realtime: bool = False) -> Trace:
        """Lock-step (as fast as possible, deterministic) or paced to the wall clock."""
        if realtime or self.controller == "hardware":
            if not self.plant.realtime:
                raise InputError("", "--realtime", "the acausal reference runs in lock-step only")
            return self._run_realtime(duration)
        h = self.cal.cycle_s
        self.plant.reserve(duration)
        progress.offer(self.plant.trace_from)
        self.plant.warm_up()  # a first compile's garbage is cyclic: collected, not kept
        # the causal plant's loop makes no cyclic garbage; the acausal reference's solver may
        quiet = collector_off() if self.plant.realtime else contextlib.nullcontext()
        try:
            with quiet:
                first = self._power_on() if self.opts.initial is not None else None
                for k in range(round(duration / h)):
                    values = first if k == 0 and first is not None else self._cycle(k, k * h)
                    self.plant.advance((k + 1) * h, values)
                    progress.tick((k + 1) * h)
        finally:
            self.close()
        return self._trace()

    def _run_realtime(self, duration: float) -> Trace:
        h_plant, h_ctrl = self.plant.h, self.cal.cycle_s
        per_cycle = round(h_ctrl / h_plant)
        grace = GRACE_S
        self.plant.reserve(duration)
        progress.offer(self.plant.trace_from)
        self.plant.warm_up()  # the first call loads the compiled kernel: not on the clock
        threaded = self.harness_bus.threaded
        steps = round(duration / h_plant)
        self.timing.reserve(steps)
        self.timing.step_s = h_plant
        late_ms, step_ms = self.timing.lateness_ms, self.timing.step_ms
        with realtime.applied(self.opts.rt) as rt:
            self.rt = rt
            try:
                # last before the clock: the controller times out 0.1 s after the power-on
                # frames
                first = self._power_on() if self.opts.initial is not None else None
            except BaseException:
                self.close()
                raise
            # Under SCHED_FIFO a sleep wakes within tens of µs, and a thread that spins all
            # the time is throttled by the kernel for 50 ms of every second
            # (sched_rt_runtime_us): it sleeps to SPIN_S before each deadline and spins only
            # the rest. Without it a sleep oversleeps by milliseconds on a loaded machine:
            # it spins, yielding where a bus reader thread needs the interpreter.
            fifo = rt.sched_fifo > 0
            stolen = realtime.steal_ms(rt.cpu)
            t0 = time.perf_counter()
            try:
                for j in range(steps):
                    due = t0 + j * h_plant
                    # Spin, as a real-time target does (sleeping oversleeps by milliseconds on
                    # a loaded machine); yield only where a bus reader thread needs the
                    # interpreter.
                    while (now := time.perf_counter()) < due:
                        if due - now > IDLE_MIN_S:
                            progress.idle(due - now)  # a live view's pieces, in the slack
                        if fifo:
                            left = due - time.perf_counter()
                            if left > SPIN_S:
                                time.sleep(left - SPIN_S)
                        elif threaded:
                            time.sleep(0)
                    start = time.perf_counter()
                    late = start - due
                    values: dict[str, float] = {}
                    if j == 0 and first is not None:
                        values = first
                    elif j % per_cycle == 0:
                        values = self._cycle(j // per_cycle, j * h_plant)
                        self._watch_answers(start, j * h_plant, grace)
                        progress.tick(j * h_plant, paced=True)
                    self.plant.advance((j + 1) * h_plant, values)
                    late_ms[j] = 1e3 * late
                    step_ms[j] = 1e3 * (time.perf_counter() - start)
                    self.timing.steps = j + 1
                    if late > h_plant:
                        self.timing.deadline_misses += 1
            except ControllerSilent as exc:
                self.close()
                raise ControllerSilent(str(exc), self._trace()) from None
            finally:
                now_stolen = realtime.steal_ms(rt.cpu)
                if stolen is not None and now_stolen is not None:
                    self.timing.steal_ms = now_stolen - stolen
                self.close()
        return self._trace()

    def _watch_answers(self, wall: float, now: float, grace: float) -> None:
        if self.egs is not None or now < grace:
            return
        limit = self.cal.watchdog["timeout_s"] * 2
        silent = wall - self._last_answer if self._last_answer > 0 else now
        if silent > limit:
            raise ControllerSilent(
                f"bus {self.bus_name}: the controller stopped answering at t = {now:.2f} s "
                f"(no {self.actuators.frames[0]} for {silent * 1e3:.0f} ms)",
                {},
            )
        since = self.port.unsent_since
        if since is not None and wall - since > limit:
            # it may still answer, but it gets no sensor frames: what it does is not a test
            raise ControllerSilent(
                f"bus {self.bus_name}: frames could not be sent for {(wall - since) * 1e3:.0f} "
                f"ms at t = {now:.2f} s ({self.port.unsent} in all): the controller stopped "
                "reading the bus",
                {},
            )

    def realtime_stats(self) -> dict[str, object] | None:
        """A paced run's deadline statistics, the frames the bus did not take and the
        real-time settings it ran with (None for a lock-step run)."""
        if not self.timing.steps:
            return None
        got = self.rt.as_dict() if self.rt is not None else {}
        return {
            **self.timing.summary(),
            "can_frames_unsent": self.port.unsent,
            "can_frames_garbled": self.port.garbled,
            "settings": got,
        }

    def _trace(self) -> Trace:
        if not self.plant.recorded_steps:
            return {"t": np.zeros(0)}
        tr: Trace = self.plant.trace()
        self.io.annotate(tr)
        return tr
