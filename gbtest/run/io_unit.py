"""The HIL I/O unit between the controller and the plant: what a bench's I/O unit does with
the wires a production EGS has (its actuator output stages, its speed and temperature
sensors) and the frames of the other ECUs on the bus (docs/hydraulics.md §2.1: the EGS's
inputs and outputs).

- ``IoUnit``, open and closed loop alike: the io faults (open circuit, short to ground or to
  battery) force the actuator inputs the plant gets and set the output stage's diagnosis
  flags; the sensor faults (offset, gain, drift, freeze, dropout, noise) change the readings
  the controller gets, never the plant.
- ``IoBus``, closed loop: the rest-bus frames (ENG_1, CHASSIS_1, GBX_SENSORS, GBX_DIAG and
  the health frames) encoded from the plant's outputs through the ``IoUnit``, and the
  controller's actuator frames decoded into the plant's next inputs (a zero-order hold, like
  a HIL output stage); what the controller reported, cycle by cycle, for the trace.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Protocol

import can
import numpy as np

from gbtest.can.actuators import DIAG_FRAME, Actuators, check_circuit, load_actuators
from gbtest.can.dbc import Codec
from gbtest.egs.calibration import RPM
from gbtest.faults.catalogue import FaultInstance
from gbtest.faults.effects import Injection
from gbtest.hydraulics.circuit import Circuit
from gbtest.mechanics.engine import Engine
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.network import Network
from gbtest.mechanics.vehicle import RoadLoad
from gbtest.scenario.model import DRIVER_INPUTS, MANUAL_GEAR
from gbtest.signals import Constant, Override, Signal
from gbtest.trace import Trace

SELECTOR_CODE_DBC = {0.0: 0, 1.0: 1, 2.0: 2, 3.0: 3}  # plant codes P R N D -> DBC lever codes
LEVER_MANUAL = 4  # DBC lever code of the manual gate
# What the I/O unit reported to the controller (frame units: rpm, °C), faults included.
SENSOR_TRACE = ("sensor/TurbineSpeed", "sensor/OutputSpeed", "sensor/OilTemperature")
# The driver's own pedal, beside the engine's after its controller's filter (in/pedal).
DRIVER_TRACE = ("driver/pedal",)
# What the controller reported on EGS_STATUS, as trace signals.
STATUS_TRACE = {
    "egs/gear_actual": "GearActual",
    "egs/gear_target": "GearTarget",
    "egs/phase": "ShiftPhase",
    "egs/emergency": "EmergencyProgram",
    "egs/fault": "FaultCode",
}
NO_LIMIT = 1e9  # N·m, the engine torque limit when the controller asks for none


class FramePort(Protocol):
    """The harness's side of the bus (``gbtest.can.bus.Port`` or a wrapper around it)."""

    def send(self, msg: can.Message) -> bool: ...  # False: the bus did not take it

    def poll(self) -> can.Message | None: ...


class IoUnit:
    """The faults at the I/O unit's wires: on the actuator inputs (and the diagnosis the
    output stage reports) and on the sensor readings."""

    def __init__(
        self,
        circuit: Circuit,
        faults: Injection,
        sensor_floor: Mapping[str, float] | None = None,
        actuators: Actuators | None = None,
    ) -> None:
        # the bus side of each actuator: the circuit's table unless another is given
        self.wiring = actuators or load_actuators(circuit.actuators)
        check_circuit(
            self.wiring, [e.name for e in circuit.eds], [m.name for m in circuit.mvs],
            circuit.file,
        )  # fmt: skip
        self.mvs = {m.name for m in circuit.mvs}
        self.full_current = {e.name: e.i_high for e in circuit.eds}  # A, an EDS's saturation
        self.sensor_floor = dict(sensor_floor or {})  # signal -> bottom of its frame range
        self.faults = faults
        self.io_faults = faults.of("io")
        self.sensor_faults = faults.of("sensor")
        self._frozen: dict[int, float] = {}  # a frozen sensor's reading, by fault

    # -- actuators -----------------------------------------------------------------------------
    def forced(self, f: FaultInstance) -> tuple[str, float]:
        """The plant input an electrical fault forces, and its value."""
        key = f"mv/{f.target}" if f.target in self.mvs else f"i/{f.target}"
        if f.spec.name == "short_to_ground":  # on at full current whatever is commanded
            return key, 1.0 if key.startswith("mv/") else self.full_current[f.target]
        return key, 0.0  # open circuit, short to battery: no current through the coil

    def input_signals(self, inputs: Mapping[str, Signal]) -> dict[str, Signal]:
        """Open loop: the input signals as the output stage passes them to the plant, each
        electrical fault forcing its input while it is active."""
        out = dict(inputs)
        for f in self.io_faults:
            key, value = self.forced(f)
            out[key] = Override(out.get(key, Constant(0.0)), value, f.start, f.end)
        return out

    def actuators(self, values: dict[str, float], now: float) -> None:
        """Closed loop: the currents and solenoid states that flow, given what the
        controller commands."""
        for f in self.io_faults:
            if f.active(now):
                key, value = self.forced(f)
                values[key] = value

    def diagnosis(self, now: float) -> dict[str, float]:
        """The diagnosis flags the output stage sets."""
        flags: dict[str, float] = {}
        for f in self.io_faults:
            if f.active(now):
                w = self.wiring.wire(f.target)
                flags[w.open_load if f.spec.name == "open_circuit" else w.short] = 1.0
        return flags

    # -- sensors -------------------------------------------------------------------------------
    def readings(self, values: dict[str, float], now: float) -> None:
        """The readings the I/O unit reports, from the true values (in the frame's units)."""
        for f in self.sensor_faults:
            if not f.active(now):
                continue
            v = values[f.target]
            name, p = f.spec.name, f.params
            if name == "offset":
                v += p["value"]
            elif name == "gain":
                v *= p["factor"]
            elif name == "drift":
                v += p["rate"] * (now - f.start)
            elif name == "freeze":
                v = self._frozen.setdefault(f.index, v)
            elif name == "dropout":
                v = self.sensor_floor.get(f.target, 0.0)
            else:  # noise
                v += float(self.faults.rng(f).normal(0.0, p["sigma"]))
            values[f.target] = v


class PedalFilter:
    """The engine controller's driveability filter (tip-in, tip-out) on the driver's pedal,
    updated once per controller cycle: first order, with one time constant as the pedal
    rises and another as it falls (0: passed as it is). What the engine makes its torque
    from; the pedal position the controller reads on the bus stays the driver's."""

    def __init__(self, tip_in_s: float, tip_out_s: float) -> None:
        self.tip_in_s, self.tip_out_s = tip_in_s, tip_out_s
        self.value: float | None = None
        self.t = 0.0

    def update(self, now: float, pedal: float) -> float:
        if self.value is None:
            self.value, self.t = pedal, now  # it starts settled
            return pedal
        dt, self.t = now - self.t, now
        tau = self.tip_in_s if pedal > self.value else self.tip_out_s
        if tau <= 0.0:
            self.value = pedal
        elif dt > 0.0:
            self.value += (pedal - self.value) * (1.0 - math.exp(-dt / tau))
        return self.value


class IoBus:
    """The I/O unit and the rest bus on the controller's CAN bus (closed loop)."""

    def __init__(
        self,
        io: IoUnit,
        codec: Codec,
        net: Network,
        driver: Mapping[str, Signal],
        oil_temp_c: float,
    ) -> None:
        self.io = io
        self.codec = codec
        self.driver = dict(driver)
        self.oil_temp_c = oil_temp_c  # °C the sensor reads before the plant's first outputs
        self.engine = next(ld for ld in net.loads if isinstance(ld, Engine))
        self.pedal = PedalFilter(self.engine.tip_in_s, self.engine.tip_out_s)
        road = next(ld for ld in net.loads if isinstance(ld, RoadLoad))
        self.radius = road.radius
        # the wheel-speed sensors: the free-rolling front wheels turn with the body, the rear
        # with the driven wheels (the same shaft where the wheels roll without slip)
        tyres = [e for e in net.friction if e.rolls]
        front = next(name for name, i in net.index.items() if i == road.shaft)
        rear = next(name for name, i in net.index.items() if i == tyres[0].b) if tyres else front
        self.front, self.rear = f"w/{front}", f"w/{rear}"
        self.counters: dict[str, int] = {}
        self.request = NO_LIMIT  # N·m, the engine torque limit the controller asks for
        self.answered = False  # the last receive() read an EGS_ACT_1
        self.status: list[tuple[float, ...]] = []  # (t, EGS_STATUS values..., readings...)
        self._status: dict[str, float] = {}
        self._readings = (0.0, 0.0, oil_temp_c, 0.0)  # the sensors read, the driver's pedal
        self._diag_signals = codec.frame(DIAG_FRAME).signals
        self._actuator_frames = set(io.wiring.frames)
        self._answer_frame = io.wiring.frames[0]  # its arrival: the controller answers
        self.turbine = f"w/{gearbox_of(net).input}"  # the speed sensors' shafts
        self.output = f"w/{gearbox_of(net).output}"

    def _send(self, port: FramePort, name: str, values: dict[str, float], now: float) -> None:
        c = self.counters.get(name, 0)
        self.counters[name] = (c + 1) & 0x0F
        fr = self.codec.frame(name)
        data = self.codec.encode(name, values, c)
        port.send(
            can.Message(arbitration_id=fr.frame_id, data=data, is_extended_id=False, timestamp=now)
        )

    def send(self, port: FramePort, k: int, now: float, outputs: Mapping[str, float]) -> None:
        """The frames due at controller cycle k (time ``now``), from the plant's newest
        outputs and the driver's inputs."""
        w_e = outputs["w/engine"]
        pedal = self.driver.get("pedal")
        ped = pedal.value(now) if pedal is not None else 0.0
        demand = self.pedal.update(now, ped)  # what the engine makes its torque from
        # The engine model again, not a plant output: its torque at this instant's demand
        # and the limit the controller asked for last (docs/hydraulics.md §2.4).
        t_drv = self.engine.driver_torque(w_e, demand)
        cap = self.engine.cap_at(outputs[self.front], outputs[self.rear])[0]
        t_act = self.engine.torque_at(w_e, demand, self.request, cap)[0]
        sel = self.driver.get("selector")
        code = SELECTOR_CODE_DBC.get(round(sel.value(now)) if sel is not None else 2.0, 2)
        manual_sig = self.driver.get(MANUAL_GEAR)
        manual = round(manual_sig.value(now)) if manual_sig is not None else 0
        if manual:
            code = LEVER_MANUAL
        w_front, w_rear = outputs[self.front], outputs[self.rear]
        brake = self.driver.get("brake")
        brake_on = brake is not None and brake.value(now) > 0.05
        eng = {
            "EngineSpeed": w_e / RPM,
            "EngineTorqueActual": t_act,
            "DriverDemandTorque": t_drv,
            "PedalPosition": 100.0 * ped,
            "TorqueInterventionAck": float(self.request < 1e8),
        }
        chassis = {
            "VehicleSpeed": 3.6 * w_front * self.radius,
            "WheelSpeedFront": w_front / RPM,
            "WheelSpeedRear": w_rear / RPM,
            "BrakePressed": float(brake_on),
        }
        sensors = {
            "TurbineSpeed": outputs[self.turbine] / RPM,
            "OutputSpeed": outputs[self.output] / RPM,
            "OilTemperature": outputs.get("T/oil", self.oil_temp_c),
            "SelectorLever": float(code),
            "ManualGear": float(manual),
        }
        if self.io.sensor_faults:
            self.io.readings(sensors, now)
        self._readings = (
            sensors["TurbineSpeed"],
            sensors["OutputSpeed"],
            sensors["OilTemperature"],
            ped,
        )
        self._send(port, "ENG_1", eng, now)
        self._send(port, "CHASSIS_1", chassis, now)
        self._send(port, "GBX_SENSORS", sensors, now)
        diag = dict.fromkeys(self._diag_signals, 0.0)
        if self.io.io_faults:
            diag |= self.io.diagnosis(now)
        self._send(port, DIAG_FRAME, diag, now)
        if k % 10 == 0:
            self._send(port, "HEALTH_ECM", {}, now)
            self._send(port, "HEALTH_DSC", {}, now)

    def receive(self, port: FramePort, now: float) -> dict[str, float]:
        """The plant's inputs from ``now`` on: the controller's actuator commands received
        since the last cycle as the output stage passes them, the driver's inputs and the
        engine torque limit; what the controller reported is recorded."""
        values: dict[str, float] = {}
        self.answered = False
        while True:
            msg = port.poll()
            if msg is None:
                break
            d = self.codec.decode(msg.arbitration_id, bytes(msg.data))
            if d is None or not d.crc_ok:
                continue
            v = d.signals
            if d.name in self._actuator_frames:
                self.answered = self.answered or d.name == self._answer_frame
                values.update(self.io.wiring.decode(d.name, v))
            elif d.name == "EGS_TORQUE_REQ":
                active = v["TorqueRequestActive"] > 0.5
                self.request = v["TorqueLimit"] if active else NO_LIMIT
            elif d.name == "EGS_STATUS":
                self._status = v
        if self.io.io_faults:
            self.io.actuators(values, now)
        for name in DRIVER_INPUTS:
            sig = self.driver.get(name)
            if sig is not None:
                values[name] = sig.value(now)
        if self.pedal.value is not None:
            values["pedal"] = self.pedal.value  # the engine's, after its controller's filter
        values["T/request"] = self.request
        st = self._status
        self.status.append((now, *(st.get(key, 0.0) for key in STATUS_TRACE.values()),
                            *self._readings))  # fmt: skip
        return values

    def annotate(self, tr: Trace) -> None:
        """Add what the controller reported and what it read, held from each cycle to the
        next, to a trace of the plant."""
        status = np.array(self.status)
        idx = np.searchsorted(status[:, 0], tr["t"], side="right") - 1
        idx = np.clip(idx, 0, len(status) - 1)
        for j, name in enumerate((*STATUS_TRACE, *SENSOR_TRACE, *DRIVER_TRACE), 1):
            tr[name] = status[idx, j]
