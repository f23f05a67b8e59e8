"""5HP24 kinematics from the topology against the closed forms of docs/mechanics.md §1.4-1.5."""

from __future__ import annotations

import json
from fractions import Fraction

import pytest
from support import REFERENCE
from typer.testing import CliRunner

from gbtest.cli import app
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.loader import load_network

GEARBOX = REFERENCE / "gearbox" / "zf5hp24.toml"
k1, k2, k3 = Fraction(31, 12), Fraction(25, 8), Fraction(18, 7)
a = (1 + k1 + k2) / (1 + k1)
# Closed forms of the Willis equations for each gear's constraints (docs/mechanics.md §1.4).
CLOSED = {
    "1": 1 + k3,
    "2": (1 + k3) * (1 + k2) / (1 + k2 + k3),
    "3": (1 + k3) * a / (a + k3),
    "4": Fraction(1),
    "5": (1 + k3) / (a + k3),
    "R": -(1 + k1) * (1 + k3) / k2,
}
PUBLISHED = {"1": 3.571, "2": 2.200, "3": 1.505, "4": 1.000, "5": 0.804, "R": -4.095}


def test_closed_forms_are_the_exact_fractions() -> None:
    exact = {"1": (25, 7), "2": (11, 5), "3": (161, 107), "4": (1, 1), "5": (86, 107)}
    exact["R"] = (-86, 21)
    for g, (p, q) in exact.items():
        assert Fraction(p, q) == CLOSED[g]


@pytest.mark.parametrize("gear", sorted(CLOSED))
def test_ratio_from_topology_equals_closed_form(gear: str) -> None:
    gb = gearbox_of(load_network(GEARBOX))
    assert abs(gb.ratio(gear) - float(CLOSED[gear])) < 1e-9
    assert round(gb.ratio(gear), 3) == PUBLISHED[gear]


def test_open_elements_slip_and_freewheel_overruns_in_forward_gears() -> None:
    gb = gearbox_of(load_network(GEARBOX))
    for gear in ("2", "3", "4", "5"):
        # FF must overrun (w_x > 0), never be driven backwards, in every forward gear above 1st.
        assert gb.kinematics[gear].slip["F"] > 0.0
    # 1st: the freewheel holds x.
    assert gb.kinematics["1"].speeds["x"] == pytest.approx(0.0, abs=1e-12)
    # 4th is a direct drive: every open element slips by exactly the input speed or not at all.
    assert gb.kinematics["4"].slip == pytest.approx({"C": 0.0, "D": 1.0, "E": 1.0, "F": 1.0})
    # 2nd (A+E): w_s = 1, w_y = 0; set 2 gives w_x = 1/(1+k2), so B slips w_x - 1 and F w_x.
    slip2 = gb.kinematics["2"].slip
    w_x = 1 / (1 + k2)
    assert slip2["B"] == pytest.approx(float(w_x - 1), abs=1e-12)
    assert slip2["F"] == pytest.approx(float(w_x), abs=1e-12)


def test_cli_json_prints_every_gear() -> None:
    res = CliRunner().invoke(app, ["gearbox", str(GEARBOX), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert set(data["gears"]) == {"R", "N", "1", "2", "3", "4", "5"}
    assert data["gears"]["R"]["elements"] == ["C", "F"]
    assert data["gears"]["R"]["ratio"] == pytest.approx(-86 / 21, abs=1e-9)
    assert data["gears"]["N"]["ratio"] is None
    assert set(data["gears"]["1"]["slip"]) == {"B", "C", "D", "E"}


def test_cli_table_uses_the_default_gearbox() -> None:
    res = CliRunner().invoke(app, ["gearbox"])
    assert res.exit_code == 0, res.output
    assert "3.5714" in res.stdout and "-4.0952" in res.stdout and "neutral" in res.stdout
