"""The virtual EGS's shift control, cycle by cycle against sensor values it is given: the
inertia phase of a power-on upshift begins on the measured speed change, its torque reduction
follows the planned deceleration, a garage shift waits for its element to hold, and a
drive-away lets the engine's torque go along a ramp (docs/hydraulics.md §2.3)."""

from __future__ import annotations

import itertools

import pytest

from gbtest.egs.calibration import RPM, Calibration, load_calibration
from gbtest.egs.controller import END, INERTIA, TORQUE, EgsController, Sensors
from gbtest.paths import reference_file

CYCLE = 0.01


@pytest.fixture(scope="module")
def cal() -> Calibration:
    return load_calibration(reference_file("egs", "calibration.toml"))


def _in_gear(cal: Calibration, gear: str) -> EgsController:
    ctrl = EgsController(cal)
    ctrl.gear, ctrl.last_selector, ctrl.awake = gear, "D", True
    return ctrl


def _upshift_to_torque_phase(cal: Calibration) -> tuple[EgsController, Sensors, float]:
    """1st at full pedal above the 1-2 line, stepped until the torque phase begins."""
    ctrl = _in_gear(cal, "1")
    w_out = cal.up["1-2"](0.9) + 50 * RPM
    s = Sensors(turbine_speed=cal.ratio["1"] * w_out, output_speed=w_out, selector="D",
                pedal=0.9, engine_torque=400.0, driver_torque=400.0, valid=True)  # fmt: skip
    now = 0.0
    while ctrl.shift is None or ctrl.shift.phase != TORQUE:
        ctrl.step(now, s)
        now += CYCLE
        assert now < 1.0, "the shift never reached its torque phase"
    return ctrl, s, now


def test_the_inertia_phase_begins_when_the_turbine_falls_below_the_old_gear(
    cal: Calibration,
) -> None:
    ctrl, s, now = _upshift_to_torque_phase(cal)
    sh = ctrl.shift
    assert sh is not None and sh.on is not None
    ctrl.step(now, s)  # the ramp's first cycle: still the old gear's speed
    assert sh.phase == TORQUE
    # the on-coming element takes over: the turbine falls 40 rpm below the old gear's speed
    s.turbine_speed -= 40 * RPM
    ctrl.step(now + CYCLE, s)
    assert sh.phase == INERTIA
    assert now + CYCLE - sh.start < cal.phases["torque_phase_s"] + 0.5  # well before the timer
    # the on-coming pressure starts where the torque phase's ramp had come to, below the
    # torque pressure it would have ramped on to
    assert sh.p_start < sh.p_torque


def test_the_torque_reduction_is_the_torque_the_planned_deceleration_takes(
    cal: Calibration,
) -> None:
    """J·α of the plan, up to torque_reduction of the driver's: none as the speed change
    begins and none at the plan's end, and the engine's torque never steps."""
    ctrl, s, now = _upshift_to_torque_phase(cal)
    s.turbine_speed -= 40 * RPM  # the speed change has begun
    sh = ctrl.shift
    assert sh is not None
    driver, most = s.driver_torque, cal.phases["torque_reduction"]
    j = cal.phases["inertia_j_kgm2"]
    limits, expected = [], []
    while sh.phase != INERTIA or sh.x_plan < 1.0:
        cmd = ctrl.step(now, s)
        now += CYCLE
        if sh.phase == INERTIA:
            x = sh.x_plan
            decel = sh.slip0 * 6.0 * x * (1.0 - x) / sh.plan_s
            expected.append(driver * (1.0 - min(j * decel / driver, most)))
            limits.append(cmd.torque_limit if cmd.torque_request else driver)
        assert now < 3.0
    assert limits == pytest.approx(expected, abs=1e-9)
    assert limits[0] == pytest.approx(driver) and limits[-1] == pytest.approx(driver)
    assert min(limits) == pytest.approx((1.0 - most) * driver)  # a full-load 1-2: the most
    steps = [abs(b - a) for a, b in itertools.pairwise(limits)]
    assert max(steps) < 0.08 * driver  # the old fixed cut stepped by 30 % in one cycle


def test_a_speed_change_late_past_the_torque_phase_starts_the_plan_then(
    cal: Calibration,
) -> None:
    """A cold fill still stroking when the torque phase runs out: the on-coming pressure
    rises on the open-loop ramp, the engine is not cut, and the plan (with its speed
    controller) begins only when the turbine falls below the old gear's speed. Planned at
    once, the controller pushed against a piston not yet at its pack."""
    ctrl, s, now = _upshift_to_torque_phase(cal)
    sh = ctrl.shift
    assert sh is not None
    while sh.phase == TORQUE:  # the turbine stays at the old gear's speed throughout
        ctrl.step(now, s)
        now += CYCLE
    t_inertia, ramp = sh.t_phase, cal.phases["inertia_ramp_bar_per_s"]
    for _ in range(10):  # 0.1 s with no speed change, well inside the stall monitor's time
        cmd = ctrl.step(now, s)
        assert sh.phase == INERTIA and sh.plan_s == 0.0
        assert sh.p_on == pytest.approx(sh.p_torque + ramp * (now - t_inertia))
        assert not cmd.torque_request or cmd.torque_limit >= s.driver_torque
        now += CYCLE
    s.turbine_speed -= 40 * RPM  # E lands: the speed change begins
    ctrl.step(now, s)
    assert sh.plan_s > 0.0 and sh.t_plan == pytest.approx(now) and sh.x_plan == 0.0
    assert not ctrl.stalled(now + cal.phases["inertia_s_full"])  # its plan counts from now


def test_a_flare_past_the_torque_phase_starts_the_plan_at_once(cal: Calibration) -> None:
    """The off-going let go before the on-coming held: the turbine runs up above the old
    gear's speed, and the plan's speed controller pulls it back (waiting for the change to
    begin on the open-loop ramp, a failed freewheel's 1->2 flared 0.2 s longer)."""
    ctrl, s, now = _upshift_to_torque_phase(cal)
    sh = ctrl.shift
    assert sh is not None
    while sh.phase == TORQUE:
        ctrl.step(now, s)
        now += CYCLE
    s.turbine_speed += 40 * RPM  # a flare
    ctrl.step(now, s)
    assert sh.plan_s > 0.0 and not sh.departed


def test_a_garage_shift_waits_until_its_element_holds(cal: Calibration) -> None:
    """N->D: until the element bites (it pulls the free-running turbine down) the engine is
    held at idle and the element's pressure stays at or above the low fill, so a slow cold
    piston goes on stroking; once it bites the engine is held at the garage torque while the
    element slips and its pressure rises; when the turbine stops, the end phase."""
    ctrl = EgsController(cal)
    s = Sensors(turbine_speed=300 * RPM, output_speed=0.0, selector="N", valid=True,
                driver_torque=400.0)  # fmt: skip
    now = 0.0
    ctrl.step(now, s)
    s.selector = "D"
    garage = cal.garage["D"]
    low = cal.fill[garage.on].low_bar
    pressures = []
    for _ in range(int(3.0 / CYCLE)):
        now += CYCLE
        cmd = ctrl.step(now, s)
        sh = ctrl.shift
        assert sh is not None and sh.kind == "garage" and sh.phase != END
        if sh.phase == INERTIA:
            break
        assert cmd.torque_request and cmd.torque_limit == cal.phases["garage_fill_torque_nm"]
        if sh.phase == TORQUE:
            assert sh.p_on >= low  # not ramped down towards its torque pressure before
    s.turbine_speed = 200 * RPM  # it bites: the turbine is pulled down, the element slips
    for _ in range(int(3.0 / CYCLE)):
        now += CYCLE
        cmd = ctrl.step(now, s)
        sh = ctrl.shift
        assert sh is not None and sh.phase == INERTIA
        assert cmd.torque_request and cmd.torque_limit == cal.phases["garage_torque_nm"]
        pressures.append(sh.p_on)
        if now > cal.phases["shift_timeout_s"]:
            break
    assert len(pressures) > 10 and pressures[-1] > pressures[0] + 1.0
    s.turbine_speed = 0.0  # it holds
    for _ in range(3):
        now += CYCLE
        ctrl.step(now, s)
    assert ctrl.shift is not None and ctrl.shift.phase == END


def test_a_drive_away_lets_the_engine_torque_go_along_a_ramp(cal: Calibration) -> None:
    ctrl = _in_gear(cal, "1")
    s = Sensors(selector="D", valid=True, driver_torque=20.0)
    ctrl.step(0.0, s)  # standing, pedal up: armed
    s.driver_torque = 400.0  # the pedal goes down
    garage, launch = cal.phases["garage_torque_nm"], cal.phases["launch_s"]
    limits = []
    now = 0.0
    while now < launch + 0.2:
        now += CYCLE
        cmd = ctrl.step(now, s)
        limits.append(cmd.torque_limit if cmd.torque_request else None)
    ramp = [x for x in limits if x is not None]
    assert ramp[0] == pytest.approx(garage, abs=1.0)
    assert all(b >= a for a, b in itertools.pairwise(ramp))
    assert len(ramp) == pytest.approx(launch / CYCLE, abs=2)
    assert limits[-1] is None  # let go: the driver's torque
    # rolling, the same pedal asks for no ramp
    ctrl2 = _in_gear(cal, "1")
    s2 = Sensors(selector="D", valid=True, driver_torque=20.0, output_speed=500 * RPM,
                 turbine_speed=cal.ratio["1"] * 500 * RPM)  # fmt: skip
    ctrl2.step(0.0, s2)
    s2.driver_torque = 400.0
    assert not ctrl2.step(CYCLE, s2).torque_request


def test_the_adaptation_learns_per_oil_temperature_band(cal: Calibration) -> None:
    a = cal.adaptation
    assert a is not None and a.learn
    assert [a.band(t) for t in (-50.0, 10.0, 39.9, 40.0, 85.0)] == [
        "cold", "cool", "cool", "warm", "hot"
    ]  # fmt: skip
    assert all(v == 0.0 for bands in a.fast_fill_s.values() for v in bands.values())
    ctrl = EgsController(cal)
    assert ctrl.adaptation is not a  # each run learns on its own copy
