"""The HIL I/O unit: electrical faults force the same actuator inputs open and closed loop,
the output stage's diagnosis, the sensor faults on the readings, the rest-bus frames encoded
from the plant's outputs and the actuator frames decoded into the plant's inputs."""

from __future__ import annotations

import can
import numpy as np
import pytest
from support import REFERENCE

from gbtest.can.dbc import Codec
from gbtest.egs.calibration import RPM
from gbtest.faults.effects import Injection
from gbtest.faults.parse import make_fault
from gbtest.hydraulics.circuit import load_circuit
from gbtest.mechanics.engine import Engine
from gbtest.mechanics.loader import load_network
from gbtest.run.io_unit import IoBus, IoUnit
from gbtest.signals import Constant, Table

CIRCUIT = load_circuit(REFERENCE / "hydraulics" / "zf5hp24.toml")
NET = load_network(CIRCUIT.mechanics)
CODEC = Codec(REFERENCE / "gearbox.dbc")
FLOOR = {k: lo for k, (lo, _) in CODEC.frame("GBX_SENSORS").limits.items()}
I_HIGH = {e.name: e.i_high for e in CIRCUIT.eds}


class Port:
    """The harness's side of a bus: what was sent, and frames waiting to be read."""

    def __init__(self, waiting: list[can.Message] | None = None) -> None:
        self.sent: list[can.Message] = []
        self.waiting = list(waiting or [])

    def send(self, msg: can.Message) -> None:
        self.sent.append(msg)

    def send_all(self, msgs: list[can.Message]) -> list[can.Message]:
        self.sent += msgs
        return msgs

    def poll(self) -> can.Message | None:
        return self.waiting.pop(0) if self.waiting else None

    def drain(self) -> list[can.Message]:
        out, self.waiting = self.waiting, []
        return out


def unit(*faults: tuple[str, str], seed: int = 0, start: float = 1.0, end: float = 2.0) -> IoUnit:
    made = [make_fault(key, target, start, end, i) for i, (key, target) in enumerate(faults)]
    return IoUnit(CIRCUIT, Injection(made, seed), FLOOR)


def frame(name: str, **values: float) -> can.Message:
    fr = CODEC.frame(name)
    data = CODEC.encode(name, {**dict.fromkeys(fr.signals, 0.0), **values}, 0)
    return can.Message(arbitration_id=fr.frame_id, data=data, is_extended_id=False)


@pytest.mark.parametrize(
    "fault,target,forced",
    [("electrical.open_circuit", "EDS3", 0.0), ("electrical.short_to_ground", "EDS3", None),
     ("electrical.short_to_battery", "MV1", 0.0), ("electrical.short_to_ground", "MV2", 1.0)],
)  # fmt: skip
def test_an_electrical_fault_forces_the_same_input_open_and_closed_loop(
    fault: str, target: str, forced: float | None
) -> None:
    io = unit((fault, target))
    key = f"mv/{target}" if target.startswith("MV") else f"i/{target}"
    value = I_HIGH[target] if forced is None else forced  # a short to ground: full current
    commanded = 0.5 if key.startswith("i/") else 0.0  # neither the forced value
    signals = io.input_signals({key: Constant(commanded), "pedal": Constant(0.3)})
    assert signals["pedal"].value(1.5) == 0.3  # the other inputs pass
    for t, active in ((0.5, False), (1.0, True), (1.999, True), (2.0, False)):
        values = {key: commanded}
        io.actuators(values, t)
        expected = value if active else commanded
        assert values[key] == signals[key].value(t) == expected, t


def test_an_electrical_fault_on_an_input_the_scenario_leaves_out_forces_it_from_zero() -> None:
    signals = unit(("electrical.short_to_ground", "EDS4")).input_signals({})
    assert signals["i/EDS4"].value(0.5) == 0.0 and signals["i/EDS4"].value(1.5) == I_HIGH["EDS4"]


def test_the_output_stage_reports_open_loads_and_shorts_while_they_last() -> None:
    io = unit(("electrical.open_circuit", "EDS5"), ("electrical.short_to_battery", "MV1"))
    assert io.diagnosis(0.5) == {}
    assert io.diagnosis(1.5) == {"OpenLoadEDS5": 1.0, "ShortMV1": 1.0}


def test_sensor_faults_change_the_readings_as_catalogued() -> None:
    true = {"TurbineSpeed": 2000.0, "OutputSpeed": 1000.0, "OilTemperature": 80.0}
    made = [make_fault("sensor.offset", "TurbineSpeed", 1.0, 2.0, 0, value=50.0),
            make_fault("sensor.gain", "OutputSpeed", 1.0, 2.0, 1, factor=1.1),
            make_fault("sensor.dropout", "OilTemperature", 1.0, 2.0, 2)]  # fmt: skip
    io = IoUnit(CIRCUIT, Injection(made), FLOOR)
    before, during = dict(true), dict(true)
    io.readings(before, 0.5)
    io.readings(during, 1.5)
    assert before == true
    assert during == {"TurbineSpeed": 2050.0, "OutputSpeed": pytest.approx(1100.0),
                      "OilTemperature": FLOOR["OilTemperature"]}  # fmt: skip
    made = [make_fault("sensor.drift", "TurbineSpeed", 1.0, 3.0, 0, rate=100.0),
            make_fault("sensor.freeze", "OutputSpeed", 1.0, 3.0, 1)]  # fmt: skip
    io = IoUnit(CIRCUIT, Injection(made), FLOOR)
    first, later = dict(true), {**true, "OutputSpeed": 1500.0}
    io.readings(first, 1.0)
    io.readings(later, 2.5)
    assert first["OutputSpeed"] == later["OutputSpeed"] == 1000.0  # frozen at the start
    assert later["TurbineSpeed"] == pytest.approx(2150.0)


def test_sensor_noise_follows_the_seed() -> None:
    def noisy(seed: int) -> list[float]:
        f = make_fault("sensor.noise", "TurbineSpeed", 0.0, 1.0, 0, sigma=15.0)
        io = IoUnit(CIRCUIT, Injection([f], seed), FLOOR)
        out = []
        for k in range(50):
            v = {"TurbineSpeed": 2000.0}
            io.readings(v, 0.01 * k)
            out.append(v["TurbineSpeed"] - 2000.0)
        return out

    assert noisy(3) == noisy(3) != noisy(4)
    assert 8.0 < float(np.std(noisy(3))) < 22.0


def test_the_rest_bus_encodes_the_plant_outputs_and_the_driver() -> None:
    driver = {"pedal": Table([0.0, 1.0, 1.0], [0.0, 0.0, 0.4]), "selector": Constant(3.0)}
    offset = make_fault("sensor.offset", "TurbineSpeed", 0.0, 9.0, 0, value=100.0)
    bus = IoBus(IoUnit(CIRCUIT, Injection([offset]), FLOOR), CODEC, NET, driver, 80.0)
    outputs = {"w/engine": 200.0, "w/wheels": 30.0, "w/body": 29.5, "w/IN": 150.0, "w/OUT": 60.0}
    port = Port()
    bus.send(port, 0, 1.5, outputs)
    names = [CODEC.decode(m.arbitration_id, bytes(m.data)) for m in port.sent]
    assert [d.name for d in names if d is not None] == [
        "ENG_1", "CHASSIS_1", "GBX_SENSORS", "GBX_DIAG", "HEALTH_ECM", "HEALTH_DSC",
    ]  # fmt: skip
    assert all(m.timestamp == 1.5 for m in port.sent)
    got = {d.name: d.signals for d in names if d is not None and d.crc_ok}
    engine = next(ld for ld in NET.loads if isinstance(ld, Engine))
    eng = got["ENG_1"]
    assert eng["EngineSpeed"] == pytest.approx(200.0 / RPM, abs=0.25)
    assert eng["PedalPosition"] == pytest.approx(40.0, abs=0.4)
    assert eng["EngineTorqueActual"] == pytest.approx(engine.torque_at(200.0, 0.4, 1e9)[0], abs=0.5)
    # the front wheels roll with the body, the rear are the driven wheels (they may spin)
    assert got["CHASSIS_1"]["WheelSpeedFront"] == pytest.approx(29.5 / RPM, abs=0.25)
    assert got["CHASSIS_1"]["WheelSpeedRear"] == pytest.approx(30.0 / RPM, abs=0.25)
    sensors = got["GBX_SENSORS"]
    assert sensors["TurbineSpeed"] == pytest.approx(150.0 / RPM + 100.0, abs=0.25)  # the fault
    assert sensors["OutputSpeed"] == pytest.approx(60.0 / RPM, abs=0.25)
    assert sensors["SelectorLever"] == 3.0 and sensors["OilTemperature"] == 80.0
    port = Port()
    bus.send(port, 1, 1.51, outputs)
    assert len(port.sent) == 4  # the health frames every 10th cycle
    counters = [CODEC.decode(m.arbitration_id, bytes(m.data)).counter for m in port.sent]  # type: ignore[union-attr]
    assert counters == [1, 1, 1, 1]


@pytest.mark.parametrize("limited", ["torque request", "traction control"])
def test_the_rest_bus_engine_gives_its_limited_torque_beside_the_drivers(limited: str) -> None:
    bus = IoBus(IoUnit(CIRCUIT, Injection([]), FLOOR), CODEC, NET, {"pedal": Constant(0.8)}, 80.0)
    engine = next(ld for ld in NET.loads if isinstance(ld, Engine))
    outputs = {"w/engine": 300.0, "w/wheels": 30.0, "w/body": 30.0, "w/IN": 250.0, "w/OUT": 90.0}
    if limited == "torque request":
        bus.request = 120.0  # as an EGS_TORQUE_REQ asks
    else:  # the driven wheels spin: the engine controller's traction control cuts
        assert engine.road is not None
        outputs["w/wheels"] = (
            30.0 + 0.5 * (engine.road.slip_max + engine.road.slip_band) / engine.road.radius
        )
    port = Port()
    bus.send(port, 0, 1.0, outputs)
    eng = CODEC.decode(port.sent[0].arbitration_id, bytes(port.sent[0].data))
    assert eng is not None and eng.name == "ENG_1"
    cap = engine.cap_at(outputs["w/body"], outputs["w/wheels"])[0]
    want = engine.torque_at(300.0, 0.8, bus.request, cap)[0]
    driver = engine.driver_torque(300.0, 0.8)
    assert want < driver - 20.0  # the limit binds
    assert eng.signals["EngineTorqueActual"] == pytest.approx(want, abs=0.5)
    assert eng.signals["DriverDemandTorque"] == pytest.approx(driver, abs=0.5)


def test_the_actuator_frames_become_the_plant_inputs() -> None:
    open_eds2 = make_fault("electrical.open_circuit", "EDS2", 0.0, 9.0, 0)
    driver = {"pedal": Constant(0.3), "brake": Constant(0.0)}
    bus = IoBus(IoUnit(CIRCUIT, Injection([open_eds2]), FLOOR), CODEC, NET, driver, 80.0)
    # the open coil passes no current, commanded or not
    assert bus.receive(Port(), 0.0) == {"i/EDS2": 0.0, "pedal": 0.3, "brake": 0.0,
                                        "T/request": 1e9}  # fmt: skip
    assert not bus.answered
    waiting = [frame("EGS_ACT_1", MV1=1.0, I_EDS1=850.0, I_EDS2=400.0, I_EDS3=100.0),
               frame("EGS_ACT_2", I_EDS4=200.0, I_EDS5=900.0),
               frame("EGS_TORQUE_REQ", TorqueRequestActive=1.0, TorqueLimit=120.0),
               frame("EGS_STATUS", GearActual=2.0, GearTarget=3.0)]  # fmt: skip
    values = bus.receive(Port(waiting), 0.01)
    assert bus.answered and bus.request == 120.0
    assert values == {
        "mv/MV1": 1.0, "mv/MV2": 0.0, "mv/MV3": 0.0, "i/EDS1": 0.85, "i/EDS2": 0.0,
        "i/EDS3": 0.1, "i/EDS4": 0.2, "i/EDS5": 0.9, "pedal": 0.3, "brake": 0.0,
        "T/request": 120.0,
    }  # fmt: skip
    # the same payloads again (as between shifts): read once, kept, the same plant inputs
    again = bus.receive(Port(waiting), 0.02)
    assert again == values and again is not values
    tr = {"t": np.array([0.005, 0.015])}
    bus.annotate(tr)
    assert list(tr["egs/gear_actual"]) == [0.0, 2.0] and list(tr["egs/gear_target"]) == [0.0, 3.0]


def test_the_rest_bus_engine_filters_the_pedal_it_makes_torque_from() -> None:
    """A tip-in follows the engine's tip_in_s, a tip-out its tip_out_s (first order, once per
    10 ms cycle); the plant gets the filtered pedal, the bus and the trace's driver/pedal the
    driver's own."""
    engine = next(ld for ld in NET.loads if isinstance(ld, Engine))
    tin, tout = engine.tip_in_s, engine.tip_out_s
    assert 0.0 < tin < tout  # the reference engine has both, the dashpot the slower
    pedal = Table([0.0, 0.5, 0.5, 2.0, 2.0], [0.0, 0.0, 0.6, 0.6, 0.0])
    bus = IoBus(IoUnit(CIRCUIT, Injection([]), FLOOR), CODEC, NET, {"pedal": pedal}, 80.0)
    outputs = {"w/engine": 200.0, "w/wheels": 30.0, "w/body": 30.0, "w/IN": 150.0, "w/OUT": 60.0}
    seen: dict[float, tuple[float, dict[str, float]]] = {}
    for k in range(300):
        now = round(0.01 * k, 10)
        port = Port()
        bus.send(port, k, now, outputs)
        eng = next(d for m in port.sent if (d := CODEC.decode(m.arbitration_id, bytes(m.data)))
                   and d.name == "ENG_1").signals  # fmt: skip
        seen[now] = (bus.receive(Port(), now)["pedal"], eng)
    # one time constant after the step, counting the cycle that sees it: exact for the
    # first-order filter updated at 10 ms with the pedal of each cycle
    rise = seen[round(0.5 + tin, 10)][0]
    assert rise == pytest.approx(0.6 * (1.0 - np.exp(-(tin + 0.01) / tin)), rel=1e-9)
    fall = seen[round(2.0 + tout, 10)][0]
    settled = 0.6 * (1.0 - np.exp(-1.5 / tin))  # 150 cycles of the rise: 0.6, to 1e-6
    assert fall == pytest.approx(settled * np.exp(-(tout + 0.01) / tout), rel=1e-9)
    p_eng, eng = seen[0.55]
    assert eng["PedalPosition"] == pytest.approx(60.0, abs=0.4)  # the driver's, on the bus
    demand = engine.driver_torque(200.0, p_eng)
    assert eng["DriverDemandTorque"] == pytest.approx(demand, abs=0.5)  # the filtered one's
    assert demand < engine.driver_torque(200.0, 0.6) - 20.0
    tr = {"t": np.array([0.555, 2.105])}
    bus.annotate(tr)
    assert tr["driver/pedal"].tolist() == [0.6, 0.0]


def test_a_pedal_filter_without_time_constants_passes_the_pedal() -> None:
    from gbtest.run.io_unit import PedalFilter

    f = PedalFilter(0.0, 0.0)
    assert [f.update(0.01 * k, p) for k, p in enumerate([0.2, 0.9, 0.1])] == [0.2, 0.9, 0.1]
    g = PedalFilter(0.1, 0.0)  # a tip-in filtered, a tip-out passed
    assert g.update(0.0, 0.0) == 0.0 and 0.0 < g.update(0.01, 1.0) < 0.1
    assert g.update(0.02, 0.0) == 0.0
