"""Mesh losses against closed forms: a lossy gear delivers eta of its input power whichever
way the power flows, a planetary set turning as a block loses nothing, a stalled set has no
loss to flip, and the compiled law is the Python one bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numba import njit

from gbtest.mechanics.loader import load_network
from gbtest.mechanics.mesh import W_ROLL, mesh_loss
from gbtest.mechanics.simulate import simulate
from gbtest.signals import Constant

GEAR = """
[[shaft]]
name = "a"
J = {ja}
w0 = {w0a}
[[shaft]]
name = "b"
J = {jb}
w0 = {w0b}
[[gear]]
name = "pair"
a = "a"
b = "b"
ratio = 3.0
efficiency = 0.95
[[torque]]
name = "drive"
shaft = "{driven}"
tau = {{ type = "input", name = "tau" }}
"""


def _gear(tmp_path: Path, driven: str) -> object:
    ja, jb = (0.0, 2.0) if driven == "a" else (2.0, 0.0)
    w0a, w0b = (30.0, 10.0)
    path = tmp_path / f"gear_{driven}.toml"
    path.write_text(GEAR.format(ja=ja, jb=jb, w0a=w0a, w0b=w0b, driven=driven))
    return load_network(path, {"tau": Constant(10.0)})


@pytest.mark.parametrize("driven", ["a", "b"])
def test_a_lossy_gear_delivers_eta_of_the_power_either_way(tmp_path: Path, driven: str) -> None:
    """w_a = 3·w_b. Driven at a (massless), b accelerates at eta·3·T/J_b; driven at b
    (massless), the power flows b -> a and a gets eta·T/3."""
    net = _gear(tmp_path, driven)
    res = simulate(net, 0.1)
    if driven == "a":
        expected = 0.95 * 3.0 * 10.0 / 2.0
        got = res.a[-1, net.index["b"]]
    else:
        expected = 0.95 * 10.0 / 3.0 / 2.0
        got = res.a[-1, net.index["a"]]
    assert got == pytest.approx(expected, rel=1e-9)
    # the dissipated energy is the 5 % of the source's work
    assert res.work_mesh[-1] == pytest.approx(0.05 * res.work_loads[-1, 0], rel=1e-6)


def test_a_set_turning_as_a_block_or_standing_still_loses_nothing() -> None:
    row = np.array([1.0, 2.5, -3.5])  # Willis: sun, ring, carrier
    for w in (np.array([40.0, 40.0, 40.0]), np.zeros(3)):
        dF = np.zeros(3)
        assert mesh_loss(row, 3, 120.0, 2, 0.02, w, dF) == 0.0
        assert not dF.any()
    # half the fade speed: half the loss torque
    w = np.array([0.5 * W_ROLL, 0.0, 0.0])
    dF = np.zeros(3)
    mesh_loss(row, 3, -100.0, 2, 0.02, w, dF)  # the sun gets +100 N·m: output
    assert dF[0] == pytest.approx(-0.5 * 0.02 * 100.0) and dF[2] == -dF[0]


def test_the_compiled_mesh_law_is_the_python_one() -> None:
    compiled = njit(mesh_loss)
    rng = np.random.default_rng(3)
    row = np.array([1.0, 3.125, -4.125, 0.0])
    for _ in range(200):
        w = rng.uniform(-300.0, 300.0, 4)
        lam = float(rng.uniform(-500.0, 500.0))
        d_py, d_nb = np.zeros(4), np.zeros(4)
        p_py = mesh_loss(row, 4, lam, 2, 0.02, w, d_py)
        p_nb = compiled(row, 4, lam, 2, 0.02, w, d_nb)
        assert p_py == p_nb and np.array_equal(d_py, d_nb)
        assert p_py >= 0.0
        assert float(d_py @ w) == pytest.approx(-p_py, rel=1e-12, abs=1e-12)  # it dissipates
