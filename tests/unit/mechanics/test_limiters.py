"""The engine controller's limiters: the fuel cut at the rev limit, the vehicle speed limit
and traction control, as torque laws and on the road (top speed in top gear, both ways of
integrating the drivetrain)."""

from __future__ import annotations

import numpy as np
import pytest
from support import REFERENCE

from gbtest.mechanics.engine import Engine
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.initial import InitialState, rolling_start
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.simulate import Simulator
from gbtest.parameters import vehicle as vehicle_parameters
from gbtest.plant.base import start_modes
from gbtest.schema import read_toml
from gbtest.signals import Constant
from gbtest.units import RPM

POWERTRAIN = REFERENCE / "powertrain" / "e39_540i.toml"
DATA = read_toml(POWERTRAIN, None)
ENG, VEH = DATA["engine"][0], DATA["vehicle"][0]


def _engine(net) -> Engine:  # type: ignore[no-untyped-def]
    return next(ld for ld in net.loads if isinstance(ld, Engine))


def test_the_rev_limiter_cuts_the_torque_to_drag_across_its_band() -> None:
    eng = _engine(load_network(POWERTRAIN))
    cut, band = ENG["rev_limit_rpm"] * RPM, ENG["rev_limit_band_rpm"] * RPM
    full = eng.full_load(cut - band)
    drag_mid, full_mid = eng.drag(cut - band / 2), eng.full_load(cut - band / 2)
    assert eng.torque_at(cut - band, 1.0, 1e9)[0] == pytest.approx(full, rel=1e-12)
    assert eng.torque_at(cut - band / 2, 1.0, 1e9)[0] == pytest.approx(
        drag_mid + 0.5 * (full_mid - drag_mid), rel=1e-12
    )
    assert eng.torque_at(cut + 1.0, 1.0, 1e9)[0] == pytest.approx(eng.drag(cut + 1.0))


def test_the_road_limiters_torque_and_its_jacobian() -> None:
    """Traction control and the speed limit cap the torque fraction; the acausal Jacobian's
    entries by the body's and the wheels' speeds are the derivatives (central differences)."""
    net = load_network(POWERTRAIN, {"pedal": Constant(1.0)})
    eng = _engine(net)
    assert eng.road is not None
    r = VEH["radius"]
    body, wheels = eng.road.body, eng.road.wheels
    w = np.zeros(net.n)
    w[eng.shaft] = 3000 * RPM
    slip_mid = VEH["traction_slip_mps"] - 0.5 * VEH["traction_band_mps"]
    for v, slip in ((20.0, 0.0), (20.0, slip_mid), (VEH["speed_limit_kmh"] / 3.6 - 0.2, 0.0)):
        w[body], w[wheels] = v / r, (v + slip) / r
        cap = eng.cap_at(w[body], w[wheels])[0]
        expected = 1.0 if slip == 0.0 and v < 60.0 else 0.5 if slip else None
        if expected is not None:
            assert cap == pytest.approx(expected, rel=1e-12)
        dF = np.zeros((net.n, net.n))
        eng.add_jacobian(0.0, w, w, dF, dF.copy())
        for i in (body, wheels):
            h = 1e-6
            up, down = w.copy(), w.copy()
            up[i] += h
            down[i] -= h
            F_up, F_down = np.zeros(net.n), np.zeros(net.n)
            eng.add_torques(0.0, up, up, F_up)
            eng.add_torques(0.0, down, down, F_down)
            numeric = (F_up[eng.shaft] - F_down[eng.shaft]) / (2 * h)
            assert dF[eng.shaft, i] == pytest.approx(numeric, rel=1e-5, abs=1e-6)


def test_top_speed_is_held_at_the_speed_limit() -> None:
    """Full pedal in top gear, lock-up closed, from just below the limit: the acausal
    drivetrain settles inside the limiter's band (the fraction of torque the road load
    needs), and without the limiter the car runs on past it."""
    gb = gearbox_of(load_network(POWERTRAIN))
    top = min((g for g in gb.gears if not gb.gears[g].neutral and gb.ratio(g) > 0), key=gb.ratio)
    v_max = VEH["speed_limit_kmh"] / 3.6
    finals = []
    for limit in (VEH["speed_limit_kmh"], 1000.0):
        inputs = {"pedal": Constant(1.0), "f/TCC": Constant(1.0)}
        inputs |= {f"f/{e}": Constant(1.0) for e in gb.gears[top].elements}
        net = load_network(POWERTRAIN, inputs, vehicle_parameters({"speed_limit_kmh": limit}))
        rs = rolling_start(net, InitialState(v_max - 1.0, top), lockup=True)
        sim = Simulator(net, method="BDF", rtol=1e-6, atol=1e-6, track_work=False)
        sim.y[: net.n], sim.y[net.n : 2 * net.n] = rs.w, rs.phi
        sim.modes = start_modes(net, rs).tolist()
        res = sim.run(12.0)
        road = next(e for e in net.friction if e.rolls)
        finals.append(float(res.w[-1, road.a]) * VEH["radius"])
    band = VEH["speed_limit_band_kmh"] / 3.6
    assert v_max - band <= finals[0] <= v_max  # km/h 248-250
    assert finals[1] > v_max + 0.5  # the car would go faster
