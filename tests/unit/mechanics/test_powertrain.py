"""The powertrain around the 5HP24: converter stall, a full-throttle launch in 1st and a 1->2
freewheel upshift driven by hand, checked against closed-form statics and kinematics."""

from __future__ import annotations

import tempfile
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq
from support import lossless_reference

from gbtest.mechanics.converter import TorqueConverter
from gbtest.mechanics.engine import Engine
from gbtest.mechanics.friction import FORWARD, STUCK
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.simulate import Result, simulate
from gbtest.signals import Constant, Ramp, Step

# the closed forms are a lossless driveline's (the losses: test_energy.py, test_mesh.py)
POWERTRAIN = lossless_reference(Path(tempfile.mkdtemp(prefix="gbtest-lossless-"))).parent.joinpath(
    "powertrain", "e39_540i.toml"
)
I1, I2 = 25 / 7, 11 / 5
K2 = Fraction(25, 8)
FINAL_DRIVE = 2.81


def _component(net, cls):  # type: ignore[no-untyped-def]
    return next(ld for ld in net.loads if isinstance(ld, cls))


def test_stall_against_the_closed_form_operating_point() -> None:
    """Vehicle braked, full throttle in 1st: the engine settles where T_e(w) = C(0)·w², the
    turbine delivers TR(0) times that, and the brake holds it times i1 x final drive."""
    inputs = {"pedal": Constant(1.0), "f/A": Constant(1.0), "brake": Constant(1.0)}
    net = load_network(POWERTRAIN, inputs=inputs)
    res = simulate(net, 3.0, dt_out=0.01)
    engine, conv = _component(net, Engine), _component(net, TorqueConverter)
    w_stall = brentq(lambda w: engine.torque(0.0, w) - conv.capacity(0.0) * w * w, 50.0, 700.0)
    t_pump = conv.capacity(0.0) * w_stall**2
    assert res.speed("engine")[-1] == pytest.approx(w_stall, rel=1e-4)
    # held: the driveline spring settles as the meshes' losses fade out at standstill
    # (mechanics.mesh.W_ROLL), a damped creep of well under a micro-radian per second left
    assert res.speed("OUT")[-1] == pytest.approx(0.0, abs=1e-6)
    # A carries the turbine torque into the gear set (tau on flange b = s is -tau_A).
    assert -res.torque("A")[-1] == pytest.approx(conv.torque_ratio(0.0) * t_pump, rel=1e-4)
    wheel_torque = conv.torque_ratio(0.0) * t_pump * I1 * FINAL_DRIVE
    # the housing holds it through the brakes (the rear on the wheels, the front and the
    # rolling resistance through the tyres on the body)
    held = sum(res.torque(e)[-1] for e in ("rear_brake", "service_brake", "vehicle.rolling"))
    assert held == pytest.approx(wheel_torque, rel=1e-6)
    assert res.mode("vehicle.tyres")[-1] == STUCK  # the tyres do not spin
    # docs/hydraulics.md §4: the scaled converter stalls near 2300 rpm at 440 N·m.
    assert 2100 < w_stall * 60 / (2 * np.pi) < 2500


@pytest.fixture(scope="module")
def shift() -> Result:
    inputs = {
        "pedal": Step(1.0, start_time=0.5),
        "f/A": Constant(1.0),
        "f/E": Ramp(1.0, 0.4, start_time=3.0),
    }
    return simulate(load_network(POWERTRAIN, inputs=inputs), 5.0, dt_out=0.001)


def test_launch_in_first_on_the_freewheel(shift: Result) -> None:
    i = (shift.t > 0.6) & (shift.t < 3.0)
    assert np.all(shift.mode("FF")[i] == STUCK)
    ratio = shift.speed("IN")[i] / shift.speed("OUT")[i]
    assert np.max(np.abs(ratio - I1)) < 1e-6
    # FF carries the reaction: +2.571 x the input torque on x (docs/mechanics.md §1.5
    # statics, inertia aside)
    assert np.all(shift.torque("F")[i] < 0.0)
    v_kmh = shift.speed("wheels") * 0.315 * 3.6
    assert v_kmh[np.searchsorted(shift.t, 3.0)] > 40.0


def test_freewheel_releases_by_itself_once_E_carries_the_reaction(shift: Result) -> None:
    (e_on,) = [ev.t for ev in shift.changes("E") if ev.old != STUCK and ev.new != STUCK]
    (ff_release,) = [ev.t for ev in shift.changes("FF") if ev.new == FORWARD]
    (e_lock,) = [ev.t for ev in shift.changes("E") if ev.new == STUCK]
    assert 3.0 <= e_on < ff_release < e_lock < 4.0

    # Torque phase: ratio still 1st while E's torque grows and FF's reaction falls to zero.
    tp = (shift.t > e_on) & (shift.t < ff_release)
    assert tp.sum() > 10
    ratio = shift.speed("IN")[tp] / shift.speed("OUT")[tp]
    assert np.max(np.abs(ratio - I1)) < 1e-6
    assert np.all(np.diff(np.abs(shift.torque("E")[tp])) > 0.0)
    assert np.all(np.diff(np.abs(shift.torque("F")[tp])) < 0.0)
    # At the release E alone holds y: in 2nd its static share is (1+k2)·k... = 1.2 x tau_A.
    j = np.searchsorted(shift.t, ff_release) - 1
    share = float(shift.torque("E")[j] / shift.torque("A")[j])
    assert share == pytest.approx(I2 - 1, rel=0.05)
    assert abs(shift.torque("F")[j]) < 0.05 * abs(shift.torque("E")[j])

    # Inertia phase: E slips, the input speed is pulled down from the 1st to the 2nd ratio.
    ip = (shift.t > ff_release) & (shift.t < e_lock)
    ratio = shift.speed("IN")[ip] / shift.speed("OUT")[ip]
    assert ratio[0] == pytest.approx(I1, abs=2e-3) and ratio[-1] == pytest.approx(I2, abs=2e-2)
    assert np.all(np.diff(ratio) < 0.0)
    assert np.all(shift.mode("E")[ip] != STUCK)

    # 2nd: E stuck, FF overruns at w_x = w_in/(1+k2).
    g2 = shift.t > e_lock + 0.01
    ratio = shift.speed("IN")[g2] / shift.speed("OUT")[g2]
    assert np.max(np.abs(ratio - I2)) < 1e-6
    assert shift.speed("x")[g2] / shift.speed("IN")[g2] == pytest.approx(float(1 / (1 + K2)))
