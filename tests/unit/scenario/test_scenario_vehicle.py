"""A scenario's [vehicle] table: values that replace the network's vehicle, on every model."""

from __future__ import annotations

from pathlib import Path

import pytest
from support import lossless_reference

from gbtest.paths import reference_file
from gbtest.run.runner import run_scenario
from gbtest.scenario.load import load_scenario
from gbtest.schema import read_toml

POWERTRAIN = read_toml(reference_file("powertrain", "e39_540i.toml"), None)
VEH = POWERTRAIN["vehicle"][0]
# the driven wheels roll with the body (their tyres stuck): their inertia slows with it
J_DRIVEN = next(s["J"] for s in POWERTRAIN["shaft"] if s["name"] == VEH["driven_wheels"])


def _coasting_in_neutral(tmp_path: Path, vehicle: str, model: str) -> Path:
    # the closed form is a lossless driveline's: the reference with its losses taken out
    circuit = lossless_reference(tmp_path / "lossless")
    path = tmp_path / f"coast_{model}.toml"
    path.write_text(f"""
[scenario]
name = "coast_in_n"
model = "{model}"
duration = 0.05
circuit = "{circuit}"

[initial]
speed_kmh = 100.0
gear = "N"

[vehicle]
{vehicle}

[inputs]
selector = "N"
"i/EDS1" = 0.5
""")
    return path


@pytest.mark.parametrize("model", ["causal", "acausal"])
@pytest.mark.parametrize("mass", [1780.0, 2500.0])
def test_the_vehicle_mass_of_a_scenario_sets_the_coast_down(
    tmp_path: Path, model: str, mass: float
) -> None:
    """Rolling in N, nothing drives the wheels: they slow under the road load on the mass
    and the wheels' inertia alone (closed form, with the scenario's mass and tyre radius;
    the driveline behind the driven wheels' compliance is not yet accelerated at t = 0)."""
    radius = 0.33
    path = _coasting_in_neutral(tmp_path, f"mass = {mass}\nradius = {radius}", model)
    sc = load_scenario(path)
    assert sc.vehicle == {"mass": mass, "radius": radius}
    tr = run_scenario(sc).trace
    v = 100 / 3.6
    rho = VEH.get("rho_air", 1.2)  # kg/m³, the vehicle's default
    f_road = 0.5 * rho * VEH["c_w"] * VEH["A_f"] * v * v + VEH["f_r"] * mass * 9.80665
    a0 = -f_road / (mass + (VEH["J_wheels"] + J_DRIVEN) / radius**2)
    assert tr["a/vehicle"][0] == pytest.approx(a0, rel=0.01)
    assert tr["v/vehicle"][0] == pytest.approx(v, rel=1e-3)
