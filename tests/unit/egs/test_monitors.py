"""The virtual EGS's monitors for a shift that does not begin (fault 7) and a turbine speed
sensor that no longer follows its wheel (fault 10), against sensor values they are given
(docs/hydraulics.md §2.6)."""

from __future__ import annotations

import pytest

from gbtest.can.actuators import load_actuators
from gbtest.can.dbc import Codec
from gbtest.egs.calibration import RPM, Calibration, load_calibration
from gbtest.egs.controller import INERTIA, TORQUE, EgsController, Sensors
from gbtest.egs.node import FAULT_RATIO, FAULT_TURBINE_SENSOR, VirtualEgs
from gbtest.hydraulics.circuit import load_circuit
from gbtest.paths import reference_file

CYCLE = 0.01


@pytest.fixture(scope="module")
def cal() -> Calibration:
    return load_calibration(reference_file("egs", "calibration.toml"))


def _upshift(
    cal: Calibration, departs: bool, syncs: bool = False
) -> tuple[EgsController, float | None]:
    """A full-pedal 1-2 stepped for 1.5 s; the turbine leaves the old gear's speed in the
    torque phase or never, and reaches the new gear's 0.2 s into the inertia phase or never.
    The first instant the controller calls the shift stalled."""
    ctrl = EgsController(cal)
    ctrl.gear, ctrl.last_selector, ctrl.awake = "1", "D", True
    w_out = cal.up["1-2"](0.9) + 50 * RPM
    s = Sensors(turbine_speed=cal.ratio["1"] * w_out, output_speed=w_out, selector="D",
                pedal=0.9, engine_torque=400.0, driver_torque=400.0, valid=True)  # fmt: skip
    for k in range(150):
        now = k * CYCLE
        sh = ctrl.shift
        if departs and sh is not None and sh.phase == TORQUE and now - sh.t_phase > 0.1:
            s.turbine_speed = cal.ratio["1"] * w_out - 60 * RPM
        if syncs and sh is not None and sh.phase == INERTIA and now - sh.t_phase > 0.2:
            s.turbine_speed = cal.ratio["2"] * w_out
        ctrl.step(now, s)
        if ctrl.stalled(now):
            return ctrl, now
    return ctrl, None


def test_an_upshift_that_does_not_begin_is_a_stalled_shift(cal: Calibration) -> None:
    ctrl, at = _upshift(cal, departs=False)
    sh = ctrl.shift
    assert at is not None and sh is not None and sh.phase == INERTIA
    # the torque phase's timer ended it, and the watchdog's time has passed since
    assert at - sh.t_phase == pytest.approx(cal.watchdog["shift_start_s"], abs=1.5 * CYCLE)
    _, never = _upshift(cal, departs=True, syncs=True)
    assert never is None
    # begun but never synchronised: stalled once the plan and the watchdog's time have passed
    ctrl, late = _upshift(cal, departs=True, syncs=False)
    sh = ctrl.shift
    assert late is not None and sh is not None and sh.departed
    wait = sh.plan_s + cal.watchdog["shift_sync_s"]
    assert late - sh.t_phase == pytest.approx(wait, abs=1.5 * CYCLE)


def _node(cal: Calibration) -> VirtualEgs:
    circuit = load_circuit(reference_file("hydraulics", "zf5hp24.toml"))
    codec = Codec(reference_file("gearbox.dbc"))
    return VirtualEgs(None, codec, cal, load_actuators(circuit.actuators))  # type: ignore[arg-type]


def _frozen_after(cal: Calibration, turbine_rpm: float, engine_rpm_per_s: float) -> int:
    """The watchdog's fault code after 2 s of a turbine reading held at turbine_rpm while
    the engine's speed ramps from idle (0: none)."""
    node = _node(cal)
    s = node.sensors
    s.selector, s.valid = "D", True
    for k in range(200):
        now = k * CYCLE
        s.engine_speed = (650.0 + engine_rpm_per_s * now) * RPM
        s.turbine_speed = turbine_rpm * RPM
        code = node._watchdog(now)
        if code:
            return code
    return 0


def test_a_frozen_turbine_reading_while_the_engine_revs_is_a_sensor_fault(
    cal: Calibration,
) -> None:
    assert _frozen_after(cal, 300.0, 2000.0) == FAULT_TURBINE_SENSOR
    assert _frozen_after(cal, 300.0, 0.0) == 0  # the engine steady: nothing to compare with
    assert _frozen_after(cal, 0.0, 2000.0) == 0  # a stalled turbine (a stall test) reads 0
    assert FAULT_RATIO != FAULT_TURBINE_SENSOR
