"""A scenario's [parameters]: any field of its circuit and network files set by path, checked
as the file's own field is, and sweepable."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from gbtest.errors import InputError
from gbtest.hydraulics.circuit import load_circuit
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.vehicle import RoadLoad
from gbtest.parameters import Parameters, parse
from gbtest.paths import reference_file
from gbtest.plant.models import make_plant
from gbtest.scenario.load import load_scenario, load_scenarios, scenarios_of

ROOT = Path(__file__).resolve().parents[3]
PAPER = ROOT / "scenarios" / "paper_n12.toml"
CIRCUIT = reference_file("hydraulics/zf5hp24.toml")


def _with(tmp_path: Path, table: str, name: str = "s.toml") -> Path:
    """paper_n12 with these lines added at its end."""
    path = tmp_path / name
    text = PAPER.read_text(encoding="utf-8").replace(
        'circuit = "hydraulics/zf5hp24.toml"', f'circuit = "{CIRCUIT.as_posix()}"'
    )
    path.write_text(text + "\n" + table, encoding="utf-8")
    return path


def _stroke(c: object, name: str) -> float:
    return next(cyl.stroke for cyl in c.cylinders if cyl.name == name)  # type: ignore[attr-defined]


def test_a_parameter_reaches_the_circuit_and_the_network(tmp_path: Path) -> None:
    sc = load_scenario(
        _with(
            tmp_path,
            '[parameters]\n"circuit.cylinder.E.stroke" = 2.6e-3\n'
            "network.brake.E.fn_max = 15000.0\n"  # a dotted key: nested tables in TOML
            '"circuit.oil.bulk_modulus" = 1.1e9\n',
        )
    )
    plant = make_plant("causal", sc.network, sc.inputs, sc.file, parameters=sc.parameters)
    assert _stroke(plant.circuit, "E") == 2.6e-3
    assert _stroke(plant.circuit, "A") == _stroke(load_circuit(CIRCUIT), "A")
    assert plant.circuit.oil.bulk_modulus == 1.1e9
    assert plant.net.element("E").fn_max == 15000.0
    # the reference files as they are: nothing of one scenario leaks into the next load
    assert _stroke(load_circuit(CIRCUIT), "E") != 2.6e-3
    assert load_network(load_circuit(CIRCUIT).mechanics).element("E").fn_max != 15000.0


def _fill_end(trace: dict[str, np.ndarray], stroke: float, after: float) -> float:
    t, x = trace["t"], trace["x/E"]
    return float(t[np.flatnonzero((t > after) & (x >= stroke * 0.999))[0]])


def test_a_longer_stroke_fills_later_at_least_in_proportion() -> None:
    """E's fill from 3 s: the fast fill ends after 50 ms either way, so the extra volume
    (area × stroke) comes at the low-fill flow, which is no larger: 30 % more stroke takes at
    least about 30 % more time to the pack (nominal: 0.18 s)."""
    sc = load_scenario(PAPER)
    nominal = _stroke(load_circuit(sc.network), "E")
    times = []
    for stroke in (nominal, 1.3 * nominal):
        params = parse({"circuit": {"cylinder": {"E": {"stroke": stroke}}}}, "test")
        plant = make_plant("causal", sc.network, sc.inputs, sc.file, parameters=params)
        times.append(_fill_end(plant.run(sc.duration), stroke, 3.0) - 3.0)
    assert 1.25 < times[1] / times[0] < 2.0, times


def test_a_sweep_sweeps_a_parameter(tmp_path: Path) -> None:
    path = _with(tmp_path, '[sweep]\n"parameters.circuit.eds.EDS5.tau" = [0.006, 0.012]\n')
    scs = load_scenarios(path)
    assert [sc.parameters.as_dict() for sc in scs] == [
        {"circuit.eds.EDS5.tau": 0.006},
        {"circuit.eds.EDS5.tau": 0.012},
    ]
    taus = [
        next(e.tau for e in load_circuit(sc.network, sc.parameters).eds if e.name == "EDS5")
        for sc in scs
    ]
    assert taus == [0.006, 0.012]
    assert scs[0].run_id() != scs[1].run_id()


def test_vehicle_table_and_parameters_are_one_mechanism(tmp_path: Path) -> None:
    sc = load_scenario(
        _with(
            tmp_path, "[vehicle]\nmass = 2000.0\n[parameters]\n'network.vehicle.*.radius' = 0.33\n"
        )
    )
    assert sc.parameters.as_dict() == {
        "network.vehicle.*.mass": 2000.0,
        "network.vehicle.*.radius": 0.33,
    }
    net = load_network(load_circuit(sc.network).mechanics, None, sc.parameters)
    cars = [ld for ld in net.loads if isinstance(ld, RoadLoad)]
    assert cars and all((ld.radius, ld.mass) == (0.33, 2000.0) for ld in cars)


@pytest.mark.parametrize(
    "line, field, says",
    [
        (
            '"circuit.cylinder.E.strok" = 2e-3',
            'parameters."circuit.cylinder.E.strok"',
            "did you mean stroke?",
        ),
        (
            '"circuit.cylinder.Q.stroke" = 2e-3',
            'parameters."circuit.cylinder.Q.stroke"',
            "no cylinder 'Q'",
        ),
        (
            '"network.clutch.E.mu" = [[0.0, 0.1]]',
            'parameters."network.clutch.E.mu"',
            "did you mean network.brake.E.mu?",
        ),
        (
            '"circuit.cylinder.E.stroke" = -1.0',
            'parameters."circuit.cylinder.E.stroke"',
            "expected",
        ),
        (
            '"circuit.cylinder.E.stroke" = "2 mm"',
            'parameters."circuit.cylinder.E.stroke"',
            "expected",
        ),
        (
            '"circuit.valve.EDS5.tau" = 0.01',
            'parameters."circuit.valve.EDS5.tau"',
            "has no 'valve'",
        ),
        (
            '"circuit.oil.X.bulk_modulus" = 1e9',
            'parameters."circuit.oil.X.bulk_modulus"',
            "[oil] is one table: expected circuit.oil.bulk_modulus",
        ),
        (
            '"gearbox.brake.E.mu" = 0.1',
            'parameters."gearbox.brake.E.mu"',
            "starts with network. or circuit.",
        ),
        ('"circuit.stroke" = 0.1', 'parameters."circuit.stroke"', "expected file.type.name.field"),
    ],
)
def test_a_bad_parameter_is_one_line_naming_the_scenario_field(
    tmp_path: Path, line: str, field: str, says: str
) -> None:
    path = _with(tmp_path, f"[parameters]\n{line}\n")
    with pytest.raises(InputError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: {field}: ") or f": {field}: " in msg, msg
    assert says in msg, msg
    assert "\n" not in msg


def test_a_drivetrain_scenario_has_no_circuit_to_set() -> None:
    doc = tomllib.loads(
        """
[scenario]
name = "d"
model = "drivetrain"
network = "networks/msl/coupled_clutches.toml"
duration = 0.1
[parameters]
"circuit.oil.bulk_modulus" = 1e9
"""
    )
    with pytest.raises(InputError, match="the drivetrain model has no circuit"):
        scenarios_of(doc, "d.toml")


def test_the_memo_keeps_loads_with_different_parameters_apart() -> None:
    a = load_circuit(CIRCUIT, parse({"circuit.cylinder.E.stroke": 2.1e-3}, "t"))
    b = load_circuit(CIRCUIT, parse({"circuit.cylinder.E.stroke": 2.2e-3}, "t"))
    c = load_circuit(CIRCUIT, Parameters())
    assert (_stroke(a, "E"), _stroke(b, "E")) == (2.1e-3, 2.2e-3)
    assert _stroke(c, "E") not in (2.1e-3, 2.2e-3)
