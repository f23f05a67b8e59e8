"""The virtual EGS as a CAN node: its only I/O is frames of ``reference/gearbox.dbc``.

Every received frame is checked (CRC, alive counter); the watchdog enters the emergency
program when the engine, chassis or sensor frames time out, when E2E errors persist beyond
the debounce, or when speeds are implausible; the EGS reports it in ``EGS_STATUS``.
"""

from __future__ import annotations

import time

from gbtest.can.actuators import DIAG_FRAME, Actuators
from gbtest.can.bus import BusPort
from gbtest.can.dbc import Codec, E2EReceiver
from gbtest.can.message import data_frame
from gbtest.egs.calibration import RPM, Calibration
from gbtest.egs.controller import Commands, EgsController, Sensors
from gbtest.egs.frames import Outgoing, incoming

WATCHED = {"ENG_1": 1, "CHASSIS_1": 2, "GBX_SENSORS": 3}  # frame -> fault code on timeout
FAULT_E2E, FAULT_SPEED, FAULT_LOAD = 4, 5, 6
FAULT_RATIO, FAULT_OUTPUT_SENSOR, FAULT_OIL_SENSOR, FAULT_TURBINE_SENSOR = 7, 8, 9, 10
SELECTORS = {0: "P", 1: "R", 2: "N", 3: "D", 4: "D"}  # 4: the manual gate, in D
LEVER_MANUAL = 4


class Debounce:
    """A monitor's debounce: it counts once it has been bad for ``seconds`` in a row."""

    __slots__ = ("seconds", "since")

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds
        self.since: float | None = None  # when it began to be bad

    def persists(self, bad: bool, now: float) -> bool:
        if not bad:
            self.since = None
            return False
        if self.since is None:
            self.since = now
            return False
        return now - self.since >= self.seconds


class VirtualEgs:
    def __init__(self, bus: BusPort, codec: Codec, cal: Calibration, actuators: Actuators) -> None:
        self.bus, self.codec, self.cal, self.actuators = bus, codec, cal, actuators
        self.flags = actuators.flags  # the diagnosis flags of its output stages
        self.ctrl = EgsController(cal)
        self.sensors = Sensors()
        # AUTOSAR E2E profile 2's MaxDeltaCounter: a counter jump of up to this many is
        # accepted (frames lost on the way), a larger one or a repeat is an error
        delta = int(cal.watchdog["e2e_max_delta"])
        self.rx = {name: E2EReceiver(max_delta=delta) for name in codec.by_name}
        # every frame compiled for the order the node holds its values in: no dict a cycle
        takes = {"ENG_1": self._take_engine, "CHASSIS_1": self._take_chassis,
                 "GBX_SENSORS": self._take_sensors, DIAG_FRAME: self._take_diag}  # fmt: skip
        self._in = incoming(codec, actuators, self.rx, takes)
        self._out = Outgoing(codec, actuators, cal.solenoids)
        self._e2e_debounce = cal.watchdog["e2e_debounce"]
        self.last_ok: dict[str, float] = {}
        self.started: float | None = None
        self.counter = 0
        self.last: Commands = Commands()
        self.open_load_frames = 0  # consecutive diagnostics frames with an open load or short
        wd = cal.watchdog
        self.ratio_bad = Debounce(wd["ratio_debounce_s"])  # the gear slips
        self.turbine_frozen = Debounce(wd["turbine_freeze_s"])  # its reading does not move
        self.turbine_last = -1.0  # rad/s, the turbine reading and the engine's when it was
        self.engine_at_freeze = 0.0  # first read
        self.output_bad = Debounce(wd["output_debounce_s"])  # output and wheel speeds part
        self.dtc = 0  # a fault that is reported without the emergency program
        self.wheel_speed = 0.0  # rad/s, mean of the wheel speeds

    def _receive(self, now: float) -> int:
        """Drain the bus; the fault code an E2E problem raises (0: none). Frames the DBC
        does not know, and the EGS's own, are passed over."""
        fault = 0
        frames, last_ok = self._in, self.last_ok
        for msg in self.bus.drain():
            rx = frames.get(msg.arbitration_id)
            if rx is None:
                continue
            data = msg.data
            if len(data) != rx.length:  # not the frame it claims to be: its CRC cannot hold
                ok = rx.e2e.check_frame(False, -1)
            else:
                ok = rx.e2e.check_frame(rx.crc(data) == data[0], data[1] & 0x0F)
            if not ok:
                if rx.e2e.consecutive_errors >= self._e2e_debounce:
                    fault = FAULT_E2E
                continue
            last_ok[rx.name] = now
            if rx.take is not None and rx.unpack is not None:
                rx.take(rx.unpack(data))
        return fault

    # what each frame's values (in frames.TAKEN order) make of the sensors
    def _take_engine(self, v: tuple[float, ...]) -> None:
        s = self.sensors
        s.engine_speed = v[0] * RPM
        s.engine_torque = v[1]
        s.driver_torque = v[2]
        s.pedal = v[3] / 100.0

    def _take_chassis(self, v: tuple[float, ...]) -> None:
        s = self.sensors
        s.vehicle_speed = v[0] / 3.6
        s.brake = v[1] > 0.5
        self.wheel_speed = 0.5 * (v[2] + v[3]) * RPM

    def _take_diag(self, flags: tuple[float, ...]) -> None:
        bad = max(flags) > 0.5  # any of them set (it has at least one)
        self.open_load_frames = self.open_load_frames + 1 if bad else 0

    def _take_sensors(self, v: tuple[float, ...]) -> None:
        s = self.sensors
        turbine, output, oil, lever, manual_gear = v
        s.turbine_speed = turbine * RPM
        s.valid = True
        s.output_speed = output * RPM
        wd = self.cal.watchdog
        if wd["oil_min_c"] <= oil <= wd["oil_max_c"]:
            s.oil_temp = oil
        else:  # implausible: substitute value, reported, no limp-home
            s.oil_temp, self.dtc = wd["oil_substitute_c"], FAULT_OIL_SENSOR
        s.selector = SELECTORS.get(int(lever), s.selector)
        manual = int(manual_gear) if int(lever) == LEVER_MANUAL else 0
        s.manual_gear = manual if 1 <= manual <= self.ctrl.top else 0

    def _watchdog(self, now: float) -> int:
        if self.started is None:
            self.started = now
        wd = self.cal.watchdog
        for name, code in WATCHED.items():
            seen = self.last_ok.get(name)
            if seen is None:
                # before its first frame: the rest of the car may still be waking up
                if now - self.started > wd["startup_s"]:
                    return code
            elif now - seen > wd["timeout_s"]:
                return code
        s = self.sensors
        if (
            s.engine_speed > wd["max_engine_rpm"] * RPM
            or s.turbine_speed > wd["max_turbine_rpm"] * RPM
        ):
            return FAULT_SPEED
        if self.open_load_frames >= wd["open_load_debounce"]:
            return FAULT_LOAD
        if self.ratio_bad.persists(self._gear_slips(), now):
            return FAULT_RATIO
        if self.ctrl.stalled(now):  # an upshift that does not begin: its gear cannot hold
            return FAULT_RATIO
        if self.turbine_frozen.persists(self._turbine_frozen(), now):
            return FAULT_TURBINE_SENSOR
        output_off = abs(s.output_speed - wd["axle_ratio"] * self.wheel_speed)
        if self.output_bad.persists(output_off > wd["output_tol_rpm"] * RPM, now):
            return FAULT_OUTPUT_SENSOR
        return 0

    def _turbine_frozen(self) -> bool:
        """The turbine speed reads the same to the bit while the engine's speed has moved by
        ``watchdog.turbine_freeze_rpm`` since it began to (a stalled turbine reads 0 and is
        left out): a speed sensor that no longer follows its wheel."""
        s, wd = self.sensors, self.cal.watchdog
        if s.turbine_speed != self.turbine_last or s.turbine_speed <= 0.0:
            self.turbine_last, self.engine_at_freeze = s.turbine_speed, s.engine_speed
            return False
        return abs(s.engine_speed - self.engine_at_freeze) > wd["turbine_freeze_rpm"] * RPM

    def _gear_slips(self) -> bool:
        """In a gear and not shifting, the turbine does not turn at ratio x output speed."""
        c, s, wd = self.ctrl, self.sensors, self.cal.watchdog
        if c.shift is not None or not c.gear.isdigit() or s.selector != "D":
            return False
        expected = self.cal.ratio[c.gear] * s.output_speed
        slip = s.turbine_speed - expected
        fw = self.cal.freewheel
        if fw is not None and c.gear == fw.gear:
            slip = max(slip, 0.0)  # the freewheel overruns in its gear when coasting: no fault
        if max(s.turbine_speed, expected) < wd["ratio_min_rpm"] * RPM:
            return False
        return abs(slip) > max(wd["ratio_tol_rpm"] * RPM, wd["ratio_tol_pct"] / 100.0 * expected)

    def cycle(self, now: float) -> Commands:
        """One 10 ms task: read, watch, control, write."""
        fault = self._receive(now)
        fault = fault or self._watchdog(now)
        cmd = self.ctrl.step(now, self.sensors, fault)
        if not cmd.fault and self.dtc:
            cmd.fault = self.dtc
        self.last = cmd
        self._send(now, cmd)
        return cmd

    def _send(self, now: float, cmd: Commands) -> None:
        c = self.counter
        self.counter = (c + 1) & 0x0F
        # received, as python-can's default
        self.bus.send_all(
            [data_frame(i, data, now, True) for i, data in self._out.payloads(cmd, c)]
        )


def serve(
    bus: BusPort,
    codec: Codec,
    cal: Calibration,
    actuators: Actuators,
    duration: float | None = None,
) -> int:
    """Run the virtual EGS on a real bus, paced to the wall clock, until stopped; cycles run."""

    egs = VirtualEgs(bus, codec, cal, actuators)  # bus: a Port
    t0 = time.perf_counter()
    k = 0
    try:
        while duration is None or k * cal.cycle_s < duration:
            due = t0 + k * cal.cycle_s
            ahead = due - time.perf_counter()
            if ahead > 0:
                time.sleep(ahead)
            egs.cycle(time.perf_counter() - t0)
            k += 1
    finally:
        bus.shutdown()
    return k
