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
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Generic, Protocol, TypeVar, cast

import can
import numpy as np

from gbtest.can.actuators import DIAG_FRAME, Actuators, Wire, check_circuit, load_actuators
from gbtest.can.dbc import Codec
from gbtest.can.kept import Kept
from gbtest.can.layout import define
from gbtest.can.message import data_frame
from gbtest.egs.calibration import RPM
from gbtest.faults.catalogue import FaultInstance
from gbtest.faults.effects import Injection
from gbtest.hydraulics.circuit import Circuit
from gbtest.mechanics.engine import NO_LIMIT, Engine
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.network import Network
from gbtest.mechanics.vehicle import RoadLoad
from gbtest.run.engine_ecu import EngineEcu
from gbtest.scenario.model import DRIVER_INPUTS, MANUAL_GEAR
from gbtest.signals import Constant, Override, Signal
from gbtest.trace import Trace

SELECTOR_CODE_DBC = {0.0: 0, 1.0: 1, 2.0: 2, 3.0: 3}  # plant codes P R N D -> DBC lever codes
LEVER_MANUAL = 4  # DBC lever code of the manual gate
T = TypeVar("T")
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


class FramePort(Protocol):
    """The harness's side of the bus (``gbtest.can.bus.Port`` or a wrapper around it)."""

    def send(self, msg: can.Message) -> bool: ...  # False: the bus did not take it

    def send_all(self, msgs: Sequence[can.Message]) -> Sequence[can.Message]: ...  # those taken

    def poll(self) -> can.Message | None: ...

    def drain(self) -> list[can.Message]: ...  # every frame waiting now, in order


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

    def flag(self, f: FaultInstance) -> str:
        """The diagnosis flag an electrical fault sets while it is active."""
        w = self.wiring.wire(f.target)
        return w.open_load if f.spec.name == "open_circuit" else w.short

    def diagnosis(self, now: float) -> dict[str, float]:
        """The diagnosis flags the output stage sets."""
        return {self.flag(f): 1.0 for f in self.io_faults if f.active(now)}

    # -- sensors -------------------------------------------------------------------------------
    def readings(self, values: dict[str, float], now: float) -> None:
        """The readings the I/O unit reports, from the true values (in the frame's units)."""
        for f in self.sensor_faults:
            if f.active(now):
                values[f.target] = self.reading(f, values[f.target], now)

    def reading(self, f: FaultInstance, v: float, now: float) -> float:
        """What an active sensor fault makes of the true value ``v``."""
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
        return v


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


# The rest-bus frames' signals in the order the I/O unit computes them (their packers'
# order: no dict per frame).
ENG = ("EngineSpeed", "EngineTorqueActual", "DriverDemandTorque", "PedalPosition",
       "TorqueInterventionAck")  # fmt: skip
CHASSIS = ("VehicleSpeed", "WheelSpeedFront", "WheelSpeedRear", "BrakePressed")
SENSORS = ("TurbineSpeed", "OutputSpeed", "OilTemperature", "SelectorLever", "ManualGear")
TORQUE_REQ = ("TorqueRequestActive", "TorqueLimit")


class _Tx:
    """One frame the rest bus sends: compiled for its values' order, with its alive counter;
    the payloads of its resting values (a diagnosis frame without a fault, a frame without
    signals), one per counter, packed once (``gbtest.can.kept``)."""

    __slots__ = ("_resting", "counter", "frame_id", "pack", "rest")

    def __init__(self, codec: Codec, name: str, order: tuple[str, ...] | list[str]) -> None:
        fr = codec.frame(name)
        self.frame_id, self.pack, self.counter = fr.frame_id, fr.layout.packer(order), 0
        self.rest = (0.0,) * len(order)
        self._resting: Kept[int, bytes] = Kept(lambda c: self.pack(self.rest, c))

    def message(self, values: Sequence[float], now: float) -> can.Message:
        c = self.counter
        self.counter = (c + 1) & 0x0F
        # sent by the harness: is_rx False from the start (the CAN log records it as it is)
        return data_frame(self.frame_id, self.pack(values, c), now, False)

    def resting(self, now: float) -> can.Message:
        """``message`` of every value 0."""
        c = self.counter
        self.counter = (c + 1) & 0x0F
        return data_frame(self.frame_id, self._resting[c], now, False)


class _Rx(Generic[T]):
    """One frame the I/O unit reads: its length, CRC and the signals it takes, compiled;
    ``read``: what a payload gives (None: not whole or not intact), once per payload
    (``gbtest.can.kept``: the controller's commands repeat between shifts)."""

    __slots__ = ("crc", "length", "read", "unpack")

    def __init__(
        self, codec: Codec, name: str, order: Sequence[str],
        make: Callable[[tuple[float, ...]], T],
    ) -> None:  # fmt: skip
        fr = codec.frame(name)
        self.length, self.crc, self.unpack = fr.length, fr.layout.crc, fr.layout.unpacker(order)

        def read(payload: bytes) -> T | None:
            return make(self.unpack(payload)) if self.ok(payload) else None

        # a dict's own lookup (``Kept``): the receive loop calls it for every frame
        self.read: Callable[[bytes], T | None] = Kept(read).__getitem__

    def ok(self, payload: bytes | bytearray) -> bool:
        """Whole and E2E-intact (the CRC of its data ID); the counter is the controller's
        to check, not the I/O unit's."""
        return len(payload) == self.length and self.crc(payload) == payload[0]


Amounts = tuple[tuple[str, float], ...]  # (plant input, value) of each wire of a frame


def _amounts(wires: Sequence[Wire]) -> Callable[[tuple[float, ...]], Amounts]:
    """What an actuator frame's signals set: each wire's plant input, the signal over its
    units per unit of the input, written out (zipping names and quotients into a mapping
    cost three times as much). A tuple: a frame's reading is kept and handed to every cycle
    that receives it, and no cycle may change it."""
    env: dict[str, Any] = {}
    pairs = []
    for i, w in enumerate(wires):
        env[f"_u{i}"] = float(w.per_unit)
        pairs.append(f"({w.plant_input!r}, v[{i}] / _u{i}), ")
    fn = define("amounts", "v", [f"return ({''.join(pairs)})"], "<gbtest.run.io_unit amounts>", env)
    return cast(Callable[[tuple[float, ...]], Amounts], fn)


class IoBus:
    """The I/O unit and the rest bus on the controller's CAN bus (closed loop).

    Every frame is compiled for the order in which the I/O unit holds its values (``_Tx``,
    ``_Rx``): a cycle builds no dict but the plant's inputs it returns."""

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
        self.ecu = EngineEcu(self.engine)
        road = next(ld for ld in net.loads if isinstance(ld, RoadLoad))
        self.radius = road.radius
        # the wheel-speed sensors: the free-rolling front wheels turn with the body, the rear
        # with the driven wheels (the same shaft where the wheels roll without slip)
        tyres = [e for e in net.friction if e.rolls]
        front = next(name for name, i in net.index.items() if i == road.shaft)
        rear = next(name for name, i in net.index.items() if i == tyres[0].b) if tyres else front
        self.front, self.rear = f"w/{front}", f"w/{rear}"
        self.request = NO_LIMIT  # N·m, the engine torque limit the controller asks for
        self.answered = False  # the last receive() read an EGS_ACT_1
        self.status: list[tuple[float, ...]] = []  # (t, EGS_STATUS values..., readings...)
        self._status = (0.0,) * len(STATUS_TRACE)  # the last EGS_STATUS, in STATUS_TRACE order
        self._readings = (0.0, 0.0, oil_temp_c, 0.0)  # the sensors read, the driver's pedal
        self.turbine = f"w/{gearbox_of(net).input}"  # the speed sensors' shafts
        self.output = f"w/{gearbox_of(net).output}"
        # the driver's signals, looked up once
        self._pedal_sig = self.driver.get("pedal")
        self._selector = self.driver.get("selector")
        self._manual = self.driver.get(MANUAL_GEAR)
        self._brake = self.driver.get("brake")
        self._driver_inputs = [(n, self.driver[n]) for n in DRIVER_INPUTS if n in self.driver]
        # the frames sent, each compiled for the order its values are computed in
        self._eng, self._chassis = _Tx(codec, "ENG_1", ENG), _Tx(codec, "CHASSIS_1", CHASSIS)
        self._sensors = _Tx(codec, "GBX_SENSORS", SENSORS)
        diag = codec.frame(DIAG_FRAME).signals
        self._diag = _Tx(codec, DIAG_FRAME, diag)
        self._health = [_Tx(codec, name, ()) for name in ("HEALTH_ECM", "HEALTH_DSC")]
        # where the faults act: a sensor fault on its reading, an io fault on its flag
        self._sensor_faults = [(f, SENSORS.index(f.target)) for f in io.sensor_faults]
        self._flags = [(f, diag.index(io.flag(f))) for f in io.io_faults]
        # the frames received: by frame id, what each is and the signals it takes
        wiring = io.wiring
        self._answer_id = codec.frame(wiring.frames[0]).frame_id  # its arrival: an answer
        # (each read as the plant inputs it sets: the signal over its units per unit, a
        # division by 1.0 giving the very value back, so every signal is divided)
        self._actuators: dict[int, _Rx[Amounts]] = {}
        for name in wiring.frames:
            wires = [w for s in codec.frame(name).signals
                     if (w := wiring.by_signal.get((name, s))) is not None]  # fmt: skip
            self._actuators[codec.frame(name).frame_id] = _Rx(
                codec, name, [w.signal for w in wires], _amounts(wires)
            )
        self._torque_id = codec.frame("EGS_TORQUE_REQ").frame_id
        self._torque = _Rx(codec, "EGS_TORQUE_REQ", TORQUE_REQ, tuple)
        self._status_id = codec.frame("EGS_STATUS").frame_id
        self._status_rx = _Rx(codec, "EGS_STATUS", list(STATUS_TRACE.values()), tuple)

    def send(self, port: FramePort, k: int, now: float, outputs: Mapping[str, float]) -> None:
        """The frames due at controller cycle k (time ``now``), from the plant's newest
        outputs and the driver's inputs."""
        w_e = outputs["w/engine"]
        ped = self._pedal_sig.value(now) if self._pedal_sig is not None else 0.0
        demand = self.pedal.update(now, ped)  # what the engine makes its torque from
        w_front, w_rear = outputs[self.front], outputs[self.rear]
        # The engine model again, not a plant output: its torque at this instant's demand
        # and the limit the controller asked for last (docs/hydraulics.md §2.4).
        t_drv, t_act = self.ecu.torques(w_e, demand, self.request, w_front, w_rear)
        sel = self._selector
        code = SELECTOR_CODE_DBC.get(round(sel.value(now)) if sel is not None else 2.0, 2)
        manual = round(self._manual.value(now)) if self._manual is not None else 0
        if manual:
            code = LEVER_MANUAL
        brake_on = self._brake is not None and self._brake.value(now) > 0.05
        eng = (w_e / RPM, t_act, t_drv, 100.0 * ped, float(self.request < 1e8))
        chassis = (3.6 * w_front * self.radius, w_front / RPM, w_rear / RPM, float(brake_on))
        sensors = [outputs[self.turbine] / RPM, outputs[self.output] / RPM,
                   outputs.get("T/oil", self.oil_temp_c), float(code), float(manual)]  # fmt: skip
        for f, i in self._sensor_faults:
            if f.active(now):
                sensors[i] = self.io.reading(f, sensors[i], now)
        self._readings = (sensors[0], sensors[1], sensors[2], ped)
        frames = [self._eng.message(eng, now), self._chassis.message(chassis, now),
                  self._sensors.message(sensors, now)]  # fmt: skip
        flags = [i for f, i in self._flags if f.active(now)]
        if flags:
            diag = list(self._diag.rest)
            for i in flags:
                diag[i] = 1.0
            frames.append(self._diag.message(diag, now))
        else:
            frames.append(self._diag.resting(now))
        if k % 10 == 0:
            frames += [tx.resting(now) for tx in self._health]
        port.send_all(frames)

    def receive(self, port: FramePort, now: float) -> dict[str, float]:
        """The plant's inputs from ``now`` on: the controller's actuator commands received
        since the last cycle as the output stage passes them, the driver's inputs and the
        engine torque limit; what the controller reported is recorded."""
        values: dict[str, float] = {}
        self.answered = False
        actuators = self._actuators
        for msg in port.drain():
            fid, data = msg.arbitration_id, bytes(msg.data)
            act = actuators.get(fid)
            if act is not None:
                amounts = act.read(data)
                if amounts is None:  # not whole or not intact
                    continue
                self.answered = self.answered or fid == self._answer_id
                values.update(amounts)
            elif fid == self._torque_id:
                torque = self._torque.read(data)
                if torque is not None:
                    active, limit = torque
                    self.request = limit if active > 0.5 else NO_LIMIT
            elif fid == self._status_id:
                status = self._status_rx.read(data)
                if status is not None:
                    self._status = status
        if self.io.io_faults:
            self.io.actuators(values, now)
        for name, sig in self._driver_inputs:
            values[name] = sig.value(now)
        if self.pedal.value is not None:
            values["pedal"] = self.pedal.value  # the engine's, after its controller's filter
        values["T/request"] = self.request
        self.status.append((now, *self._status, *self._readings))
        return values

    def annotate(self, tr: Trace) -> None:
        """Add what the controller reported and what it read, held from each cycle to the
        next, to a trace of the plant."""
        status = np.array(self.status)
        idx = np.searchsorted(status[:, 0], tr["t"], side="right") - 1
        idx = np.clip(idx, 0, len(status) - 1)
        for j, name in enumerate((*STATUS_TRACE, *SENSOR_TRACE, *DRIVER_TRACE), 1):
            tr[name] = status[idx, j]
