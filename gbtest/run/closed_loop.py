"""The closed loop over CAN, in lock-step: plant at 1 kHz, controller at 100 Hz, rest-bus
frames at their DBC cycle times, all on simulated time (deterministic, as fast as possible).

Each 10 ms: the rest bus sends the frames that are due, encoded from the plant's newest
outputs (timestamps are simulated time); the controller runs its cycle on what it received and
answers with its actuator frames; the harness decodes them and holds them on the plant's
inputs for the next 10 ms (zero-order hold, like a HIL output stage).
"""

from __future__ import annotations

import gc
import itertools
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import numpy as np

from gbtest.can.bus import BusSpec, BusUnavailable, open_port
from gbtest.can.dbc import Codec
from gbtest.can.faultbus import FaultBus
from gbtest.can.record import RecordingPort
from gbtest.egs.calibration import RPM, load_calibration
from gbtest.egs.node import VirtualEgs
from gbtest.errors import InputError
from gbtest.faults.catalogue import FaultInstance
from gbtest.faults.effects import Injection
from gbtest.mechanics.engine import Engine
from gbtest.mechanics.initial import InitialState
from gbtest.mechanics.vehicle import RoadLoad
from gbtest.paths import reference_file
from gbtest.plant.base import Plant
from gbtest.plant.models import make_plant
from gbtest.run.start import rolling
from gbtest.scenario.model import DRIVER_INPUTS, MANUAL_GEAR
from gbtest.signals import Signal
from gbtest.trace import Trace

SELECTOR_CODE_DBC = {0.0: 0, 1.0: 1, 2.0: 2, 3.0: 3}  # plant codes P R N D -> DBC lever codes
LEVER_MANUAL = 4  # DBC lever code of the manual gate
# What the I/O unit reported to the controller (frame units: rpm, °C), faults included.
SENSOR_TRACE = ("sensor/TurbineSpeed", "sensor/OutputSpeed", "sensor/OilTemperature")
_channels = itertools.count()
POWER_ON_S = 0.3  # s of wall time another controller node gets to answer the initial state
GRACE_S = 2.0  # s for an external controller to start answering


@dataclass
class LoopOptions:
    calibration: dict[str, Any] = field(default_factory=dict)  # overrides by table
    faults: list[FaultInstance] = field(default_factory=list)
    seed: int = 0  # for the faults that draw random numbers
    oil_temp_c: float = 80.0  # °C reported on GBX_SENSORS (the plant has no thermal model)
    initial: InitialState | None = None  # a rolling start (None: at rest)
    vehicle: dict[str, float] = field(default_factory=dict)  # overrides of the network's


class ControllerSilent(BusUnavailable):
    """The controller stopped answering; the trace recorded so far is kept."""

    def __init__(self, message: str, trace: Trace) -> None:
        super().__init__(message)
        self.trace = trace


@dataclass
class Timing:
    """Real-time statistics of a paced run (ms), in buffers sized before the clock starts so
    that recording them allocates nothing on the clock."""

    steps: int = 0
    deadline_misses: int = 0
    lateness_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    step_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def reserve(self, n: int) -> None:
        self.lateness_ms = np.full(n, 0.0)  # touched now, not on the clock
        self.step_ms = np.full(n, 0.0)

    def summary(self) -> dict[str, float]:
        n = self.steps
        late = self.lateness_ms[:n] if n else np.zeros(1)
        step = self.step_ms[:n] if n else np.zeros(1)
        return {
            "steps": self.steps,
            "deadline_miss_pct": 100.0 * self.deadline_misses / max(self.steps, 1),
            "p50_lateness_ms": float(np.percentile(late, 50)),
            "p99_lateness_ms": float(np.percentile(late, 99)),
            "max_lateness_ms": float(late.max()),
            "p99_step_ms": float(np.percentile(step, 99)),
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
        self.driver = dict(inputs)
        # the manual-gate gear is for the controller only: the valve body sees D
        inputs = {k: v for k, v in inputs.items() if k != MANUAL_GEAR}
        # The reference advances between controller instants too, in lock-step only.
        self.plant: Plant = make_plant(
            model, circuit, inputs, source, closed_loop=True, vehicle=self.opts.vehicle
        )
        self.codec = Codec(reference_file("gearbox.dbc"))
        self.cal = load_calibration(
            reference_file("egs", "calibration.toml"), self.opts.calibration
        )
        self.inject = Injection(
            self.opts.faults,
            self.opts.seed,
            {e.name: e.i_high for e in self.plant.circuit.eds},
            {k: lo for k, (lo, _) in self.codec.frame("GBX_SENSORS").limits.items()},
        )
        # the plant faults due at t = 0 act from the start (of a rolling start too)
        self.plant.schedule_faults(self.inject.plant_schedule())
        self._io_faults, self._sensor_faults = self.inject.of("io"), self.inject.of("sensor")
        self._diag_signals = self.codec.frame("GBX_DIAG").signals
        self.engine = next(ld for ld in self.plant.net.loads if isinstance(ld, Engine))
        self.radius = next(ld.radius for ld in self.plant.net.loads if isinstance(ld, RoadLoad))
        # buses last: nothing below may fail and leave them open
        self.controller = controller
        self.egs: VirtualEgs | None = None
        self.harness_bus: Any  # a port, or the fault-injecting wrapper around it
        if controller == "virtual":
            spec = bus or BusSpec("virtual", f"gbtest-loop-{next(_channels)}")
            self.harness_bus = open_port(spec)
            self.egs = VirtualEgs(open_port(spec), self.codec, self.cal)
        else:
            if bus is None:
                raise InputError(
                    source, "--bus", "a hardware controller needs --bus INTERFACE:CHANNEL"
                )
            self.harness_bus = open_port(bus)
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
        self.counters: dict[str, int] = {}
        self.status: list[tuple[float, ...]] = []
        self._status: dict[str, float] = {}
        self._request = 1e9
        self._readings = (0.0, 0.0, self.opts.oil_temp_c)
        self._last_answer = -1.0  # wall time of the controller's last actuator frame
        self.source = source
        self.timing = Timing()

    def close(self) -> None:
        self.harness_bus.shutdown()
        if self.egs is not None:
            self.egs.bus.shutdown()

    # -- rest bus ------------------------------------------------------------------------------
    def _send(self, name: str, values: dict[str, float], now: float) -> None:
        c = self.counters.get(name, 0)
        self.counters[name] = (c + 1) & 0x0F
        fr = self.codec.frame(name)
        data = self.codec.encode(name, values, c)
        self.harness_bus.send(
            can.Message(arbitration_id=fr.frame_id, data=data, is_extended_id=False, timestamp=now)
        )

    def _rest_bus(self, k: int, now: float, request: float) -> None:
        out = self.plant.output  # before the first step: the plant's initial speeds
        w_e = out("w/engine")
        pedal = self.driver.get("pedal")
        ped = pedal.value(now) if pedal is not None else 0.0
        t_drv = self.engine.driver_torque(w_e, ped)
        t_act = self.engine.torque_at(w_e, ped, request)[0]
        sel = self.driver.get("selector")
        code = SELECTOR_CODE_DBC.get(round(sel.value(now)) if sel is not None else 2.0, 2)
        manual_sig = self.driver.get(MANUAL_GEAR)
        manual = round(manual_sig.value(now)) if manual_sig is not None else 0
        if manual:
            code = LEVER_MANUAL
        w_wheels = out("w/wheels")
        radius = self.radius
        brake = self.driver.get("brake")
        brake_on = brake is not None and brake.value(now) > 0.05
        eng = {
            "EngineSpeed": w_e / RPM,
            "EngineTorqueActual": t_act,
            "DriverDemandTorque": t_drv,
            "PedalPosition": 100.0 * ped,
            "TorqueInterventionAck": float(request < 1e8),
        }
        chassis = {
            "VehicleSpeed": 3.6 * w_wheels * radius,
            "WheelSpeedFront": w_wheels / RPM,
            "WheelSpeedRear": w_wheels / RPM,
            "BrakePressed": float(brake_on),
        }
        sensors = {
            "TurbineSpeed": out("w/IN") / RPM,
            "OutputSpeed": out("w/OUT") / RPM,
            "OilTemperature": self.opts.oil_temp_c,
            "SelectorLever": float(code),
            "ManualGear": float(manual),
        }
        if self._sensor_faults:
            self.inject.sensors(sensors, now)
        self._readings = (
            sensors["TurbineSpeed"],
            sensors["OutputSpeed"],
            sensors["OilTemperature"],
        )
        self._send("ENG_1", eng, now)
        self._send("CHASSIS_1", chassis, now)
        self._send("GBX_SENSORS", sensors, now)
        diag = dict.fromkeys(self._diag_signals, 0.0)
        if self._io_faults:
            diag |= self.inject.diagnosis(now)
        self._send("GBX_DIAG", diag, now)
        if k % 10 == 0:
            self._send("HEALTH_ECM", {}, now)
            self._send("HEALTH_DSC", {}, now)

    def _actuators(self) -> tuple[dict[str, float], float]:
        """Decode the controller's answer into plant inputs and the engine torque limit."""
        values: dict[str, float] = {}
        while True:
            msg = self.harness_bus.poll()
            if msg is None:
                return values, self._request
            d = self.codec.decode(msg.arbitration_id, bytes(msg.data))
            if d is None or not d.crc_ok:
                continue
            v = d.signals
            if d.name == "EGS_ACT_1":
                self._last_answer = time.perf_counter()
                for j in (1, 2, 3):
                    values[f"mv/MV{j}"] = v[f"MV{j}"]
                for j in (1, 2, 3):
                    values[f"i/EDS{j}"] = v[f"I_EDS{j}"] / 1000.0
            elif d.name == "EGS_ACT_2":
                values["i/EDS4"] = v["I_EDS4"] / 1000.0
                values["i/EDS5"] = v["I_EDS5"] / 1000.0
            elif d.name == "EGS_TORQUE_REQ":
                active = v["TorqueRequestActive"] > 0.5
                self._request = v["TorqueLimit"] if active else 1e9
            elif d.name == "EGS_STATUS":
                self._status = v

    def _cycle(self, k: int, now: float) -> dict[str, float]:
        """One controller cycle: rest bus out, the controller's answer in."""
        self._rest_bus(k, now, self._request)
        if self.egs is not None:
            self.egs.cycle(now)
        values, request = self._actuators()
        if self._io_faults:
            self.inject.actuators(values, now)
        for name in DRIVER_INPUTS:
            sig = self.driver.get(name)
            if sig is not None:
                values[name] = sig.value(now)
        values["T/request"] = request
        st = self._status
        keys = ("GearActual", "GearTarget", "ShiftPhase", "EmergencyProgram", "FaultCode")
        self.status.append((now, *(st.get(key, 0.0) for key in keys), *self._readings))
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

    def run(self, duration: float, realtime: bool = False) -> Trace:
        """Lock-step (as fast as possible, deterministic) or paced to the wall clock."""
        if realtime or self.controller == "hardware":
            if not self.plant.realtime:
                raise InputError("", "--realtime", "the acausal reference runs in lock-step only")
            return self._run_realtime(duration)
        h = self.cal.cycle_s
        self.plant.reserve(duration)
        try:
            first = self._power_on() if self.opts.initial is not None else None
            for k in range(round(duration / h)):
                values = first if k == 0 and first is not None else self._cycle(k, k * h)
                self.plant.advance((k + 1) * h, values)
        finally:
            self.close()
        return self._trace()

    def _run_realtime(self, duration: float) -> Trace:
        h_plant, h_ctrl = self.plant.h, self.cal.cycle_s
        per_cycle = round(h_ctrl / h_plant)
        grace = GRACE_S
        self.plant.reserve(duration)
        self.plant.warm_up()  # the first call loads the compiled kernel: not on the clock
        threaded = self.harness_bus.reader is not None
        steps = round(duration / h_plant)
        self.timing.reserve(steps)
        late_ms, step_ms = self.timing.lateness_ms, self.timing.step_ms
        # A cyclic collection stops the interpreter for milliseconds; the loop's garbage is
        # acyclic (freed by reference counting), so collecting before the clock is enough.
        gc.collect()
        gc.disable()
        try:
            # last before the clock: the controller times out 0.1 s after the power-on frames
            first = self._power_on() if self.opts.initial is not None else None
        except BaseException:
            gc.enable()
            self.close()
            raise
        t0 = time.perf_counter()
        try:
            for j in range(steps):
                due = t0 + j * h_plant
                # Spin, as a real-time target does (sleeping oversleeps by milliseconds on a
                # loaded machine); yield only where a bus reader thread needs the interpreter.
                while time.perf_counter() < due:
                    if threaded:
                        time.sleep(0)
                start = time.perf_counter()
                late = start - due
                values: dict[str, float] = {}
                if j == 0 and first is not None:
                    values = first
                elif j % per_cycle == 0:
                    values = self._cycle(j // per_cycle, j * h_plant)
                    self._watch_answers(start, j * h_plant, grace)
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
            gc.enable()
            self.close()
        return self._trace()

    def _watch_answers(self, wall: float, now: float, grace: float) -> None:
        if self.egs is not None or now < grace:
            return
        silent = wall - self._last_answer if self._last_answer > 0 else now
        if silent > self.cal.watchdog["timeout_s"] * 2:
            raise ControllerSilent(
                f"bus {self.bus_name}: the controller stopped answering at t = {now:.2f} s "
                f"(no EGS_ACT_1 for {silent * 1e3:.0f} ms)",
                {},
            )

    def _trace(self) -> Trace:
        if not self.plant.recorded_steps:
            return {"t": np.zeros(0)}
        tr: Trace = self.plant.trace()
        status = np.array(self.status)
        idx = np.searchsorted(status[:, 0], tr["t"], side="right") - 1
        idx = np.clip(idx, 0, len(status) - 1)
        names = ("egs/gear_actual", "egs/gear_target", "egs/phase", "egs/emergency", "egs/fault",
                 *SENSOR_TRACE)  # fmt: skip
        for j, name in enumerate(names, 1):
            tr[name] = status[idx, j]
        return tr
