"""Friction elements against closed-form solutions: slip-dependent mu, breakaway with peak."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gbtest.mechanics.friction import BACKWARD, FORWARD, FREE, STUCK
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.simulate import simulate

TWO_INERTIAS = """
[[shaft]]
name = "J1"
J = 1.0
w0 = 10.0
[[shaft]]
name = "J2"
J = 1.0
[[clutch]]
name = "c"
a = "J1"
b = "J2"
fn_max = 10.0
mu = [[0.0, 0.3], [10.0, 0.5]]
f_normalized = 1.0
"""


def test_slip_dependent_mu_follows_the_closed_form(tmp_path: Path) -> None:
    # s = w1 - w2: ds/dt = -c (m0 + m1 s), c = cgeo fn (1/J1 + 1/J2) -> exponential decay.
    (tmp_path / "n.toml").write_text(TWO_INERTIAS)
    res = simulate(load_network(tmp_path / "n.toml"), 2.0)
    c, m0, m1, s0 = 20.0, 0.3, 0.02, 10.0
    t_lock = math.log((s0 + m0 / m1) / (m0 / m1)) / (c * m1)
    (lock,) = res.changes("c")
    assert lock.new == STUCK and lock.t == pytest.approx(t_lock, abs=1e-6)
    before = res.t < t_lock
    s = (s0 + m0 / m1) * np.exp(-c * m1 * res.t[before]) - m0 / m1
    assert np.max(np.abs(-res.slip("c")[before] - s)) < 1e-6
    assert np.all(res.mode("c")[before] == BACKWARD)
    # Stuck afterwards: both at the momentum-conserving common speed.
    assert res.speed("J2")[-1] == pytest.approx(5.0, abs=1e-9)


BRAKE_RAMP = """
[[shaft]]
name = "J"
J = 2.0
[[torque]]
name = "drive"
shaft = "J"
tau = { type = "ramp", height = 30.0, duration = 3.0 }
[[brake]]
name = "b"
shaft = "J"
fn_max = 100.0
cgeo = 0.2
peak = 1.5
mu = [[0.0, 0.5]]
f_normalized = 1.0
"""


def test_breakaway_at_peak_capacity_then_kinetic_torque(tmp_path: Path) -> None:
    # tau0 = 0.5 * 0.2 * 100 = 10 N·m; it holds up to peak * tau0 = 15 N·m, i.e. t = 1.5 s.
    (tmp_path / "b.toml").write_text(BRAKE_RAMP)
    res = simulate(load_network(tmp_path / "b.toml"), 3.0)
    (brk,) = res.changes("b")
    assert brk.new == FORWARD and brk.t == pytest.approx(1.5, abs=1e-6)
    held = res.t < 1.5
    assert np.max(np.abs(res.speed("J")[held])) < 1e-12
    assert res.torque("b")[held][-1] == pytest.approx(15.0 * (res.t[held][-1] / 1.5), rel=1e-6)
    # Sliding: J dw/dt = 10 t - 10, from w = 0 at 1.5 s.
    t = res.t[res.t > 1.5]
    w = (5.0 * (t**2 - 1.5**2) - 10.0 * (t - 1.5)) / 2.0
    assert np.max(np.abs(res.speed("J")[res.t > 1.5] - w)) < 1e-6


# A brake let go while it holds a tiny torque, as brake D when the emergency program vents it
# (hydraulic_eds2_stuck, 10.543 s: D holds 4.3 µN·m as its piston leaves the pack): its
# capacity 1000·f meets the torque only TORQUE/1000 s before it vanishes at 100 s, so one ulp
# of t (1.4e-14 s) changes the capacity by more than BREAKAWAY_RTOL of itself. No time the
# root finder can stop at has the torque within that margin of the capacity.
BRAKE_LET_GO = """
[[shaft]]
name = "J"
J = 1.0
[[torque]]
name = "drive"
shaft = "J"
tau = TORQUE
[[brake]]
name = "b"
shaft = "J"
fn_max = 1000.0
mu = [[0.0, 1.0]]
f_normalized = { type = "ramp", height = -1.0, duration = 1.0, offset = 1.0, start_time = 99.0 }
"""


@pytest.mark.parametrize("torque", [1e-8, 1e-6])
def test_breakaway_where_the_capacity_collapses_faster_than_time_resolves(
    tmp_path: Path, torque: float
) -> None:
    # It chattered: the event iteration found the torque short of the capacity by more than
    # the margin and kept the brake stuck, and the next segment found the same root at once.
    (tmp_path / "b.toml").write_text(BRAKE_LET_GO.replace("TORQUE", repr(torque)))
    res = simulate(load_network(tmp_path / "b.toml"), 100.5, t_eval=np.array([0.0, 99.0, 100.5]))
    brk, free = res.changes("b")
    assert brk.new == FORWARD and brk.t == pytest.approx(100.0 - torque / 1000.0, abs=1e-12)
    assert free.new == FREE and free.t == 100.0
    assert res.stats["segments"] < 10
    # Sliding for a nanosecond at most, then free: the torque accelerates the shaft alone.
    assert res.speed("J")[-1] == pytest.approx(0.5 * torque, rel=1e-6)
