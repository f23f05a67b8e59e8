"""The driven axle's tyres: traction limit with load transfer against the closed form of a
rear-driven car (Gillespie), the sliding force over the table, braking, grades and the limit
cases, on the E39 powertrain's mechanics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import REFERENCE

from gbtest.errors import InputError
from gbtest.mechanics.friction import BACKWARD, FORWARD, STUCK, FrictionElement, effective_mu
from gbtest.mechanics.initial import InitialState, rolling_start
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.network import Network
from gbtest.mechanics.simulate import simulate
from gbtest.parameters import vehicle as vehicle_parameters
from gbtest.schema import read_toml
from gbtest.signals import Constant, Step
from gbtest.units import G

POWERTRAIN = REFERENCE / "powertrain" / "e39_540i.toml"
VEH = read_toml(POWERTRAIN, None)["vehicle"][0]
NO_TRACTION_CONTROL = {"traction_slip_mps": 1000.0}


def _launch(road: float, **vehicle: float) -> tuple[Network, object]:
    """Full throttle in 1st on the freewheel from rest, no traction control."""
    inputs = {
        "pedal": Step(1.0, 0.0, 0.1),
        "f/A": Constant(1.0),
        "road/friction": Constant(road),
    }
    net = load_network(POWERTRAIN, inputs, vehicle_parameters({**NO_TRACTION_CONTROL, **vehicle}))
    return net, simulate(net, 1.5, dt_out=1e-4)


def _tyres(net: Network) -> FrictionElement:
    return next(e for e in net.friction if e.rolls)


def _limit(road: float, mu_s: float, direction: float) -> float:
    """Gillespie's traction limit of the rear axle, as a torque at the wheel (N·m):
    F = mu·W·psi / (1 − direction·mu·h/L) with mu = the road's share of the tyre's."""
    mu = road * mu_s
    h_l = VEH["cg_height"] / VEH["wheelbase"]
    w_axle = VEH["mass"] * G * VEH["axle_share"]
    return VEH["radius"] * mu * w_axle / (1.0 - direction * mu * h_l)


@pytest.mark.parametrize("road", [1.0, 0.5])
def test_the_tyres_break_away_at_the_closed_form_traction_limit(road: float) -> None:
    net, res = _launch(road)
    tyres = _tyres(net)
    breaks = [ev for ev in res.changes(tyres.name) if ev.new == FORWARD]
    assert breaks, "the rear wheels never spin at full throttle in 1st"
    t_break = breaks[0].t
    mu_s = VEH["tyre_peak"] * VEH["tyre_mu"][0][1]
    before = res.t < t_break
    tau = res.torque(tyres.name)
    # stuck until the drive torque reaches the limit, which it does not exceed
    assert np.all(res.mode(tyres.name)[before & (res.t > 0.0)] == STUCK)
    # (the element's torque in the MSL sign: positive while it drives the body)
    assert np.max(tau[before]) <= _limit(road, mu_s, 1.0) * (1.0 + 1e-6)
    # the last sample before the event, at most 0.1 ms before it
    assert tau[before][-1] == pytest.approx(_limit(road, mu_s, 1.0), rel=2e-3)
    # the acceleration it gives the body: 0.55-0.7 g on dry asphalt (issue 14), half on wet
    a_peak = np.max(res.a[:, net.index["body"]][before]) * VEH["radius"] / G
    assert (0.55 < a_peak < 0.7) if road == 1.0 else (0.25 < a_peak < 0.35)


def test_sliding_tyres_follow_their_table_with_the_load_they_transfer() -> None:
    road = 0.5
    net, res = _launch(road)
    tyres = _tyres(net)
    sliding = res.mode(tyres.name) == FORWARD
    assert np.count_nonzero(sliding) > 100
    slip = res.slip(tyres.name)[sliding]
    h_l = VEH["cg_height"] / VEH["wheelbase"]
    pts = np.array(VEH["tyre_mu"])
    mu = np.interp(slip, pts[:, 0], pts[:, 1])  # inside the table: linear, as the element
    expected = [
        VEH["radius"] * VEH["mass"] * G * VEH["axle_share"] * effective_mu(m, road, h_l, 1.0)
        for m in mu
    ]
    assert res.torque(tyres.name)[sliding] == pytest.approx(expected, rel=1e-9)
    assert np.max(slip * VEH["radius"]) > 1.0  # m/s: the wheels visibly spin on a wet road


def test_braking_unloads_the_driven_axle_and_grades_load_it() -> None:
    net = load_network(POWERTRAIN, {"road/grade": Constant(0.2)})
    tyres = _tyres(net)
    mu_s = VEH["tyre_peak"] * VEH["tyre_mu"][0][1]
    theta = math.atan(0.2)
    h_l = VEH["cg_height"] / VEH["wheelbase"]
    share = VEH["axle_share"] * math.cos(theta) + h_l * math.sin(theta)  # uphill: more on the rear
    for direction in (FORWARD, BACKWARD):
        mu = mu_s / (1.0 - direction * mu_s * h_l)
        expected = VEH["radius"] * VEH["mass"] * G * share * mu
        assert tyres.tau0_max(0.0, False, direction) == pytest.approx(expected, rel=1e-12)
    assert tyres.tau0_max(0.0, False, BACKWARD) < tyres.tau0_max(0.0, False, FORWARD)


def test_without_load_transfer_a_tyre_is_a_plain_friction_element() -> None:
    """Limit case cg_height = 0: the capacity is peak·mu(0)·r·m·g·psi, both ways."""
    net = load_network(POWERTRAIN, parameters=vehicle_parameters({"cg_height": 0.0}))
    tyres = _tyres(net)
    plain = VEH["tyre_peak"] * VEH["tyre_mu"][0][1] * VEH["radius"] * VEH["mass"] * G
    for direction in (FORWARD, BACKWARD):
        assert tyres.tau0_max(0.0, False, direction) == pytest.approx(
            plain * VEH["axle_share"], rel=1e-12
        )


def test_a_rolling_start_rolls_the_driven_wheels_with_the_body() -> None:
    net = load_network(POWERTRAIN)
    rs = rolling_start(net, InitialState(30.0, "3"))
    tyres = _tyres(net)
    assert net.friction.index(tyres) in rs.stuck
    assert rs.w[tyres.b] == pytest.approx(rs.w[tyres.a], abs=1e-9)
    assert rs.w[tyres.a] * VEH["radius"] == pytest.approx(30.0, rel=1e-12)


@pytest.mark.parametrize(
    "fields, field",
    [
        ({"tyre_mu": [[0.0, 1.0], [10.0, 0.7]]}, "tyre_mu"),  # falls at its end: reaches 0
        ({"tyre_mu": [[0.0, 0.0]]}, "tyre_mu"),
        ({"cg_height": 3.0}, "cg_height"),  # the transfer would leave no load
        ({"axle_share": 1.5}, "axle_share"),
    ],
)
def test_bad_tyre_data_is_refused_naming_the_field(fields: dict, field: str) -> None:
    with pytest.raises(InputError) as err:
        load_network(POWERTRAIN, parameters=vehicle_parameters(fields))
    assert f".{field}" in str(err.value) or field in str(err.value)
