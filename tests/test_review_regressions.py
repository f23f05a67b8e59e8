"""Regressions found in review: Jacobians against finite differences, chunked causal runs,
pack-contact events on a one-way clutch, and bad input that once gave tracebacks."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import REFERENCE, ROOT
from typer.testing import CliRunner

from gbtest.cli import app
from gbtest.errors import InputError
from gbtest.hydraulics.actuation import MvTrajectory
from gbtest.hydraulics.circuit import Mv
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.simulate import Simulator
from gbtest.plant import AcausalPlant, CausalPlant
from gbtest.scenario import load_scenario
from gbtest.signals import Ramp

PAPER_FILE = ROOT / "scenarios" / "paper_n12.toml"
PAPER = load_scenario(PAPER_FILE)


def _fd_jacobian(sim: Simulator, t: float, y: np.ndarray) -> np.ndarray:
    Jn = np.zeros((len(y), len(y)))
    for j in range(len(y)):
        h = max(abs(y[j]) * 1e-7, 1e-9)
        yp, ym = y.copy(), y.copy()
        yp[j] += h
        ym[j] -= h
        Jn[:, j] = (sim._rhs(t, yp) - sim._rhs(t, ym)) / (2 * h)
    return Jn


def _assert_jacobian_matches(sim: Simulator) -> None:
    t, y = sim.t, sim.y.copy()
    J, Jn = sim._jac(t, y), _fd_jacobian(sim, t, y)
    scale = np.abs(Jn).max(axis=1, keepdims=True) + 1e-12
    # The work rows of a drivetrain run are left 0 on purpose (nothing reads them).
    rows = slice(0, 2 * sim.n) if sim.coupling is None else slice(None)
    err = np.abs(J - Jn)[rows] / scale[rows]
    # relative to each row's largest entry; a wrong term is O(1), central differences 1e-4
    assert err.max() < 2e-3, np.unravel_index(np.argmax(err), err.shape)


@pytest.mark.parametrize("t_end", [0.6, 1.3, 3.1, 3.3])
def test_acausal_jacobian_against_finite_differences(t_end: float) -> None:
    plant = AcausalPlant(PAPER.network, PAPER.inputs)
    plant.sim.run(t_end, dt_out=0.01)
    _assert_jacobian_matches(plant.sim)


def test_mechanics_jacobian_with_slip_dependent_mu(tmp_path: Path) -> None:
    (tmp_path / "n.toml").write_text(
        '[[shaft]]\nname = "J1"\nJ = 1.0\nw0 = 10.0\n[[shaft]]\nname = "J2"\nJ = 2.0\n'
        '[[spring_damper]]\nname = "sd"\na = "housing"\nb = "J2"\nc = 50.0\nd = 2.0\n'
        '[[clutch]]\nname = "c"\na = "J1"\nb = "J2"\nfn_max = 10.0\n'
        "mu = [[0.0, 0.3], [5.0, 0.5], [20.0, 0.4]]\nf_normalized = 1.0\n"
    )
    sim = Simulator(load_network(tmp_path / "n.toml"))
    sim.run(0.3)
    assert sim.modes[0] != 0  # still sliding: the slip slope is in play
    _assert_jacobian_matches(sim)


def test_chunked_causal_run_is_bit_identical_to_one_run() -> None:
    whole = CausalPlant(PAPER.network, PAPER.inputs).run(PAPER.duration)
    plant = CausalPlant(PAPER.network, PAPER.inputs)
    parts = [plant.run(t) for t in (1.0, 2.5, 3.001, PAPER.duration)]
    for key in ("t", "p/A", "p/E", "w/IN", "mode/E", "x/E"):
        joined = np.concatenate([p[key] for p in parts])
        assert np.array_equal(joined, whole[key]), key


def test_causal_step_must_divide_the_run() -> None:
    plant = CausalPlant(PAPER.network, PAPER.inputs, step=3e-4, source="x.toml")
    with pytest.raises(InputError, match=r"x\.toml: plant\.step: the step 0\.0003 s must divide"):
        plant.run(0.5)


COAST = (
    PAPER_FILE.read_text()
    .replace("values = [0.0, 0.0, 0.3, 0.3]", "values = [0.0, 0.0, 0.3, 0.3, 0.0]")
    .replace("times = [0.0, 1.5, 1.5, 10.0]", "times = [0.0, 1.5, 1.5, 3.9, 3.9]")
    .replace("times = [0.0, 1.0, 1.0, 3.0, 3.0], values = [0, 0, 1, 1, 0]",
             "times = [0.0, 1.0, 1.0, 3.0, 3.0, 4.0, 4.0], values = [0, 0, 1, 1, 0, 0, 1]")
    .replace("duration = 5.0", "duration = 4.6")
)  # fmt: skip


def test_pack_contact_of_f_does_not_lock_the_overrunning_freewheel(tmp_path: Path) -> None:
    """2->1 coast downshift: F is applied while FF overruns; no speed may jump.

    The shift is harsh (open loop), so accelerations change abruptly at the lock: the second
    difference of a speed stays at a few rad/s. A forced lock (the old bug) jumped the speeds
    by tens of rad/s within one event (second differences of 18-24 rad/s)."""
    (tmp_path / "coast.toml").write_text(COAST)
    sc = load_scenario(tmp_path / "coast.toml")
    for plant in (AcausalPlant(sc.network, sc.inputs), CausalPlant(sc.network, sc.inputs)):
        tr = plant.run(sc.duration)
        late = tr["t"][1:-1] > 3.9
        for shaft in ("w/OUT", "w/x"):
            kink = np.abs(np.diff(tr[shaft], 2))[late].max()
            assert kink < 8.0, (plant.model, shaft, kink)
        assert tr["gear/actual"][-1] == 1.0  # the downshift happened


def test_mv_switches_where_a_sloped_command_crosses_one_half() -> None:
    traj = MvTrajectory(Mv("MV1", 0.005, 0.010, 0.004), Ramp(height=1.0, duration=1.0))
    # crosses 0.5 at 0.5 s; then 5 ms dead time and 4 ms travel
    assert traj.position(0.504) == 0.0
    assert traj.position(0.507) == pytest.approx(0.5)
    assert traj.position(0.51) == 1.0


def _write_scenario(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "old,new,message",
    [
        ('element = "A"\n', 'element = "AA"\n', "cylinder 'A'.element: no friction element 'AA'"),
        ('shaft = "engine"\nout = "line"', 'shaft = "crank"\nout = "line"', "no shaft 'crank'"),
        ('centrifugal = { shaft = "IN"', 'centrifugal = { shaft = "INX"', "no shaft 'INX'"),
        ('supply = "line"\nout = "pilot"', 'supply = "tank"\nout = "pilot"',
         "only an orifice may draw on or drain to the tank"),
    ],
)  # fmt: skip
def test_circuit_cross_reference_errors_name_the_circuit(
    tmp_path: Path, old: str, new: str, message: str
) -> None:
    ref = tmp_path / "reference"
    shutil.copytree(REFERENCE, ref)
    circ = ref / "hydraulics" / "zf5hp24.toml"
    text = circ.read_text()
    assert old in text
    circ.write_text(text.replace(old, new, 1))
    args = ["run", str(PAPER_FILE), "--out", str(tmp_path / "r")]
    res = CliRunner().invoke(app, args, env={"GBTEST_REFERENCE": str(ref)})
    assert res.exit_code == 2, res.output
    assert "zf5hp24.toml" in res.stderr and message in res.stderr, res.stderr
    assert "Traceback" not in res.output


@pytest.mark.parametrize(
    "file,old,new,field",
    [
        ("paper_n12.toml", '"i/EDS3" = 0.0', '"i/EDS9" = 0.0', "inputs.i/EDS9"),
        ("stall_test.toml", "brake = 1.0", 'brake = 1.0\n"f/AA" = 1.0', "inputs.f/AA"),
    ],
)
def test_unknown_inputs_are_refused_naming_the_file(
    tmp_path: Path, file: str, old: str, new: str, field: str
) -> None:
    text = (ROOT / "scenarios" / file).read_text()
    assert old in text
    path = _write_scenario(tmp_path, text.replace(old, new, 1))
    with pytest.raises(InputError, match=f"{path}: {field}: unknown input"):
        load_scenario(path)


def test_limits_fail_on_empty_windows_and_nan(tmp_path: Path) -> None:
    from gbtest.scoring import check_expectations

    sc = load_scenario(ROOT / "scenarios" / "stall_test.toml")
    net = load_network(sc.network)
    t = np.linspace(0.0, 3.0, 301)
    trace = {"t": t, "w/engine": np.full_like(t, 230.0), "v/vehicle": np.zeros_like(t)}
    assert check_expectations(sc, trace, ["1"], [], net) == []
    trace["v/vehicle"][150] = np.nan
    assert any("not a number" in f for f in check_expectations(sc, trace, ["1"], [], net))
    trace["v/vehicle"][150] = 0.0
    trace["t"] = t * 0.5  # the run ends at 1.5 s: the engine window [2.5, 3] s is empty
    assert any("no samples" in f for f in check_expectations(sc, trace, ["1"], [], net))


def test_run_on_the_acausal_model_with_plant_options(tmp_path: Path) -> None:
    text = PAPER_FILE.read_text().replace('model = "causal"', 'model = "acausal"')
    text = text.replace("[inputs]", '[plant]\nmethod = "LSODA"\nstep = 0.001\n\n[inputs]')
    path = _write_scenario(tmp_path, text, "acausal.toml")
    res = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    entry = json.loads((tmp_path / "r" / "summary.json").read_text())["scenarios"][0]
    assert entry["model"] == "acausal" and entry["gear_sequence"] == ["N", "1", "2"]


def test_gear_names_are_checked(tmp_path: Path) -> None:
    text = (REFERENCE / "gearbox" / "zf5hp24.toml").read_text()
    path = tmp_path / "g.toml"
    path.write_text(text.replace('5 = { elements = ["B", "D"] }', 'M5 = { elements = ["B", "D"] }'))
    res = CliRunner().invoke(app, ["gearbox", str(path)])
    assert res.exit_code == 2 and "gearbox.gears.M5: a gear is named R, a number" in res.stderr


def test_compare_refuses_a_folder_and_bad_tolerances() -> None:
    res = CliRunner().invoke(app, ["compare", "acausal", "causal", str(ROOT / "scenarios")])
    assert res.exit_code == 2 and "is a folder" in res.stderr
    res = CliRunner().invoke(app, ["compare", "acausal", "causal", "--time-tol", "0"])
    assert res.exit_code == 2 and "--time-tol: expected a time > 0 s" in res.stderr
