"""The closed loop over CAN, in lock-step: plant at 1 kHz, controller at 100 Hz, rest-bus
frames at their DBC cycle times, all on simulated time (deterministic, as fast as possible).

Each 10 ms: the rest bus sends the frames that are due, encoded from the plant's newest
outputs (timestamps are simulated time); the controller runs its cycle on what it received and
answers with its actuator frames; the harness decodes them and holds them on the plant's
inputs for the next 10 ms (zero-order hold, like a HIL output stage).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

from gbtest.can.bus import BusSpec, open_bus
from gbtest.can.dbc import Codec
from gbtest.egs.calibration import RPM, load_calibration
from gbtest.egs.node import VirtualEgs
from gbtest.mechanics.engine import Engine
from gbtest.paths import reference_file
from gbtest.plant import CausalPlant, Trace
from gbtest.scenario import DRIVER_INPUTS
from gbtest.signals import Signal

SELECTOR_CODE_DBC = {0.0: 0, 1.0: 1, 2.0: 2, 3.0: 3}  # plant codes P R N D -> DBC lever codes
_channels = itertools.count()


@dataclass
class LoopOptions:
    calibration: dict[str, Any] = field(default_factory=dict)  # overrides by table
    silence: dict[str, float] = field(default_factory=dict)  # frame -> time it stops, s


class ClosedLoop:
    """A plant, the virtual EGS and the rest bus on one virtual CAN bus."""

    def __init__(
        self,
        circuit: Any,
        inputs: Mapping[str, Signal],
        options: LoopOptions | None = None,
        source: str = "<inputs>",
    ) -> None:
        self.opts = options or LoopOptions()
        self.driver = dict(inputs)
        self.plant = CausalPlant(circuit, inputs, source=source)
        self.codec = Codec(reference_file("gearbox.dbc"))
        self.cal = load_calibration(
            reference_file("egs", "calibration.toml"), self.opts.calibration
        )
        spec = BusSpec("virtual", f"gbtest-loop-{next(_channels)}")
        self.harness_bus = open_bus(spec)
        self.egs = VirtualEgs(open_bus(spec), self.codec, self.cal)
        self.engine = next(ld for ld in self.plant.net.loads if isinstance(ld, Engine))
        self.counters: dict[str, int] = {}
        self.status: list[tuple[float, ...]] = []
        self._status: dict[str, float] = {}

    def close(self) -> None:
        self.harness_bus.shutdown()
        self.egs.bus.shutdown()

    # -- rest bus ------------------------------------------------------------------------------
    def _send(self, name: str, values: dict[str, float], now: float) -> None:
        silenced = self.opts.silence.get(name)
        if silenced is not None and now >= silenced:
            return
        c = self.counters.get(name, 0)
        self.counters[name] = (c + 1) & 0x0F
        fr = self.codec.frame(name)
        data = self.codec.encode(name, values, c)
        self.harness_bus.send(
            can.Message(arbitration_id=fr.frame_id, data=data, is_extended_id=False, timestamp=now)
        )

    def _rest_bus(self, k: int, now: float, row: np.ndarray | None, request: float) -> None:
        p = self.plant

        def out(name: str) -> float:
            return p.output(row, name) if row is not None else 0.0

        w_e = out("w/engine") if row is not None else float(p.w[p.net.index["engine"]])
        pedal = self.driver.get("pedal")
        ped = pedal.value(now) if pedal is not None else 0.0
        t_drv = self.engine.driver_torque(w_e, ped)
        t_act = self.engine.torque_at(w_e, ped, request)[0]
        sel = self.driver.get("selector")
        code = SELECTOR_CODE_DBC.get(round(sel.value(now)) if sel is not None else 2.0, 2)
        w_wheels = out("w/wheels")
        radius = 0.315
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
            "OilTemperature": 80.0,
            "SelectorLever": float(code),
        }
        self._send("ENG_1", eng, now)
        self._send("CHASSIS_1", chassis, now)
        self._send("GBX_SENSORS", sensors, now)
        if k % 10 == 0:
            self._send("HEALTH_ECM", {}, now)
            self._send("HEALTH_DSC", {}, now)

    def _actuators(self) -> tuple[dict[str, float], float]:
        """Decode the controller's answer into plant inputs and the engine torque limit."""
        values: dict[str, float] = {}
        request = 1e9
        while True:
            msg = self.harness_bus.recv(0.0)
            if msg is None:
                return values, request
            d = self.codec.decode(msg.arbitration_id, bytes(msg.data))
            if d is None or not d.crc_ok:
                continue
            v = d.signals
            if d.name == "EGS_ACT_1":
                for j in (1, 2, 3):
                    values[f"mv/MV{j}"] = v[f"MV{j}"]
                for j in (1, 2, 3):
                    values[f"i/EDS{j}"] = v[f"I_EDS{j}"] / 1000.0
            elif d.name == "EGS_ACT_2":
                values["i/EDS4"] = v["I_EDS4"] / 1000.0
                values["i/EDS5"] = v["I_EDS5"] / 1000.0
            elif d.name == "EGS_TORQUE_REQ" and v["TorqueRequestActive"] > 0.5:
                request = v["TorqueLimit"]
            elif d.name == "EGS_STATUS":
                self._status = v

    def run(self, duration: float) -> Trace:
        h = self.cal.cycle_s
        n = round(duration / h)
        row: np.ndarray | None = None
        request = 1e9
        self._status = {}
        try:
            for k in range(n):
                now = k * h
                self._rest_bus(k, now, row, request)
                self.egs.cycle(now)
                values, request = self._actuators()
                for name in DRIVER_INPUTS:
                    sig = self.driver.get(name)
                    if sig is not None:
                        values[name] = sig.value(now)
                values["T/request"] = request
                st = self._status
                keys = ("GearActual", "GearTarget", "ShiftPhase", "EmergencyProgram")
                self.status.append((now, *(st.get(k, 0.0) for k in keys)))
                row = self.plant.advance((k + 1) * h, values)
        finally:
            self.close()
        tr = self.plant.trace()
        status = np.array(self.status)
        idx = np.searchsorted(status[:, 0], tr["t"], side="right") - 1
        idx = np.clip(idx, 0, len(status) - 1)
        names = ("egs/gear_actual", "egs/gear_target", "egs/phase", "egs/emergency")
        for j, name in enumerate(names, 1):
            tr[name] = status[idx, j]
        return tr
