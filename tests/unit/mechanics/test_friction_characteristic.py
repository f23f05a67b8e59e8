"""The friction characteristic mu(slip, oil temperature, face pressure) (docs/mechanics.md
§4.5): the tables as the loader reads them, the reference linings' shape, and both plant
formulations applying the same product of tables as the element's own equation."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from support import REFERENCE, ROOT

from gbtest.errors import InputError
from gbtest.hydraulics.circuit import pack_force
from gbtest.mechanics.friction import BACKWARD, FORWARD, film_drag
from gbtest.mechanics.loader import load_network
from gbtest.plant.models import make_plant
from gbtest.scenario.load import load_scenario

NET = """
[network]
name = "one clutch"

[[shaft]]
name = "a"
J = 1.0
w0 = 10.0

[[shaft]]
name = "b"
J = 1.0

[[clutch]]
name = "K"
a = "a"
b = "b"
fn_max = 1000.0
cgeo = 0.5
mu = [[0.0, 0.10], [10.0, 0.12]]
{extra}
f_normalized = 0.5
"""


def _net(tmp_path: Path, extra: str) -> Path:
    f = tmp_path / "k.toml"
    f.write_text(NET.format(extra=extra))
    return f


def test_the_factors_multiply_mu_and_hold_at_their_ends(tmp_path: Path) -> None:
    net = load_network(_net(tmp_path, 'mu_temperature = [[0.0, 1.1], [100.0, 0.9]]\n'
                                      'mu_pressure = [[0.0, 1.0], [1.0, 0.8]]'))  # fmt: skip
    e = net.element("K")
    e.set_oil(50.0, 1.0)
    assert e.k_temp == pytest.approx(1.0)
    e.set_oil(150.0, 1.0)  # beyond the table: held at 0.9
    assert e.k_temp == pytest.approx(0.9)
    # fn = 500 N: pressure factor 0.9; slip 5 rad/s: mu 0.11
    assert e.mu(5.0, 500.0) == pytest.approx(0.9 * 0.9 * 0.11)
    assert e.mu(5.0, 2000.0) == pytest.approx(0.9 * 0.8 * 0.11)  # held at fn_max's
    assert e.sliding_torque(0.0, 5.0, FORWARD) == pytest.approx(0.5 * 500.0 * 0.9 * 0.9 * 0.11)
    assert e.tau0_max(0.0, False) == pytest.approx(0.5 * 500.0 * 0.9 * 0.9 * 0.10)
    # viscosity: the film's drag scales with it, its level with its fourth root
    e.drag, e.drag_max, e.drag_ref = 0.02, 2.0, None
    e.set_oil(20.0, 4.0)
    assert (e.drag, e.drag_max) == pytest.approx((0.08, 2.0 * 4.0**0.25))
    e.set_oil(80.0, 1.0)
    assert (e.drag, e.drag_max) == pytest.approx((0.02, 2.0))


def test_without_the_tables_mu_is_the_msl_table(tmp_path: Path) -> None:
    e = load_network(_net(tmp_path, "")).element("K")
    e.set_oil(-30.0, 50.0)
    assert e.mu(5.0, 500.0) == 0.11 and e.mu(0.0, 1000.0) == 0.10


@pytest.mark.parametrize(
    "extra,where",
    [
        ("mu_temperature = [[0.0, 1.0], [50.0, 0.0]]", "mu_temperature"),
        ("mu_pressure = [[0.5, 1.0], [0.2, 1.0]]", "mu_pressure"),
    ],
)
def test_bad_factor_tables_are_refused(tmp_path: Path, extra: str, where: str) -> None:
    with pytest.raises(InputError, match=rf"clutch 'K'\.{where}"):
        load_network(_net(tmp_path, extra))


def test_the_reference_linings_rise_with_slip_and_fall_as_the_oil_warms() -> None:
    net = load_network(REFERENCE / "powertrain" / "e39_540i.toml")
    for name in ("A", "B", "C", "D", "E", "F", "TCC"):
        e = net.element(name)
        w = np.linspace(0.0, 400.0, 401)
        mu = np.array([e.mu_pos(x) for x in w])
        assert mu[0] == pytest.approx(0.12) and e.peak * mu[0] == pytest.approx(0.14, abs=1e-4)
        assert np.all(np.diff(mu) >= 0.0), name  # d mu / d slip >= 0: no judder
        assert mu[50] > mu[0]
        t = [e.mu_temperature.clamped(x) for x in (-20.0, 20.0, 80.0, 120.0)]
        assert t[2] == 1.0 and all(a > b for a, b in itertools.pairwise(t)), name
        assert e.mu_pressure.clamped(1.0) < e.mu_pressure.clamped(0.0) == 1.0


@pytest.mark.parametrize("model,rel", [("acausal", 1e-9), ("causal", 0.03)])
def test_the_plants_slip_torque_is_the_elements_equation(model: str, rel: float) -> None:
    """A engages slipping in paper_n12's N -> 1 at 20 °C oil: its recorded torque against
    film drag + cgeo·fn·mu_factor·k(T)·k(fn/fn_max)·mu(|slip|), fn from the pack travel.
    (The causal model records the torque it applied over the step, a step behind the
    speeds and pack: a few per cent while the pack closes.)"""
    sc = load_scenario(ROOT / "scenarios" / "paper_n12.toml")
    plant = make_plant(model, sc.network, sc.inputs, oil_temp_c=20.0)
    tr = plant.run(2.0)
    e = plant.net.element("A")
    cyl = plant.circuit.cylinder("A")
    wr = tr["w/s"] - tr["w/IN"]
    fn = np.array([max(pack_force(x, cyl.stroke, cyl.pack_stiffness)[0], 0.0) for x in tr["x/A"]])
    mode = tr["mode/A"]
    slipping = ((mode == FORWARD) | (mode == BACKWARD)) & (fn > 0.0) & (abs(wr) > 0.5)
    assert slipping.sum() > 20
    assert e.mu_temperature.clamped(float(tr["T/oil"][0])) == pytest.approx(1.03)
    assert e.drag_ref is not None
    d, d_max = e.drag_ref
    oil = plant.circuit.oil
    want = []
    for x, f, temp in zip(wr[slipping], fn[slipping], tr["T/oil"][slipping], strict=True):
        mu = e.mu_temperature.clamped(float(temp)) * e.load_factor(f) * e.mu_pos(abs(x))
        r = oil.viscosity_ratio(float(temp))
        drag = film_drag(x, d * r, d_max * r**0.25)[0]
        want.append(drag + np.sign(x) * e.cgeo * f * mu)
    np.testing.assert_allclose(tr["tau/A"][slipping], want, rtol=rel)
