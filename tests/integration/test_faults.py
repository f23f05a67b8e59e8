"""The fault catalogue and fault injection: every catalogued fault acts, each class changes
the closed-loop run against the nominal one, each fault scenario's reaction holds, and random
faults follow the seed."""

from __future__ import annotations

import shutil
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from support import ROOT
from typer.testing import CliRunner

from gbtest.can.dbc import Codec
from gbtest.can.faultbus import FaultBus
from gbtest.cli import app
from gbtest.faults.catalogue import catalogue, load_class
from gbtest.faults.effects import (
    BUS_EFFECTS,
    IO_EFFECTS,
    PLANT_EFFECTS,
    SENSOR_EFFECTS,
    Injection,
    has_effect,
    rng_for,
)
from gbtest.faults.parse import make_fault
from gbtest.plant.faults import PLANT_FAULTS
from gbtest.run.runner import ScenarioResult, run_scenario
from gbtest.scenario.load import load_scenario

FAULT_SCENARIOS = sorted((ROOT / "scenarios" / "faults").glob("*.toml"))
CLASSES = ("electrical", "hydraulic", "mechanical", "sensor", "can")


def test_every_catalogued_fault_has_an_effect_and_no_effect_is_uncatalogued() -> None:
    cat = catalogue()
    assert {spec.cls for spec in cat.values()} == set(CLASSES)
    by_acts = {"io": IO_EFFECTS, "sensor": SENSOR_EFFECTS, "bus": BUS_EFFECTS}
    for key, spec in cat.items():
        assert has_effect(spec), key
        if spec.acts == "plant":
            kind, _ = PLANT_EFFECTS[key]
            assert kind in PLANT_FAULTS, key
    assert set(PLANT_EFFECTS) == {k for k, s in cat.items() if s.acts == "plant"}
    for acts, names in by_acts.items():
        assert set(names) == {s.name for s in cat.values() if s.acts == acts}


def _user_catalogue(tmp_path: Path, extra: str, file: str = "hydraulic.toml") -> Path:
    """A copy of the catalogue with ``extra`` appended to one of its files."""
    folder = tmp_path / "faults"
    shutil.copytree(ROOT / "faults", folder)
    (folder / file).write_text((folder / file).read_text() + extra)
    return folder


def _check_fault(tmp_path: Path, fault: str, target: str) -> tuple[int, str]:
    scenario = tmp_path / "s.toml"
    text = (ROOT / "scenarios" / "paper_n12.toml").read_text()
    scenario.write_text(text + f'\n[[fault]]\nfault = "{fault}"\ntarget = "{target}"\n')
    res = CliRunner().invoke(app, ["check", str(scenario)])
    return res.exit_code, res.stderr


def _fault_entry(name: str, description: str = "d") -> str:
    return (f'\n[[fault]]\nname = "{name}"\ndescription = "{description}"\ntargets = "pump"\n'
            'reaction = "r"\n')  # fmt: skip


@pytest.mark.parametrize(
    "added,fault,says",
    [
        (_fault_entry("pump_wear", "again"), "hydraulic.pump_wear",
         "fault 'pump_wear': hydraulic.pump_wear is catalogued twice"),
        (_fault_entry("ghost"), "hydraulic.ghost",
         "fault[0].fault: hydraulic.ghost is in the catalogue"),
    ],
    ids=["catalogued-twice", "no-effect"],
)  # fmt: skip
def test_a_user_catalogue_error_is_refused_by_check(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, added: str, fault: str, says: str
) -> None:
    """A fault named twice once let the later one win; one with no effect behind it gave a
    KeyError at run time."""
    monkeypatch.setenv("GBTEST_FAULTS", str(_user_catalogue(tmp_path, added)))
    code, err = _check_fault(tmp_path, fault, "pump")
    assert code == 2 and says in err and "Traceback" not in err, err


def test_a_megabyte_of_fault_name_is_not_echoed(tmp_path: Path) -> None:
    code, err = _check_fault(tmp_path, "x" * 1_000_000, "pump")
    (line,) = err.splitlines()
    assert code == 2 and "fault[0].fault: unknown fault" in line and len(line) < 400, line[:500]


def test_a_broken_catalogue_file_names_file_and_field(tmp_path: Path) -> None:
    from gbtest.errors import InputError

    bad = tmp_path / "x.toml"
    bad.write_text('[class]\nname = "x"\nacts = "plant"\n[[fault]]\nname = "a"\n'
                   'description = "d"\nreaction = "r"\ntargets = "gearbox"\n')  # fmt: skip
    with pytest.raises(InputError, match=r"x.toml: fault\[0\].targets: expected one of"):
        load_class(bad)


@cache
def _run(path: Path) -> ScenarioResult:
    return run_scenario(load_scenario(path))


@cache
def _nominal(duration: float) -> ScenarioResult:
    sc = load_scenario(ROOT / "scenarios" / "faults" / "can_engine_timeout.toml")
    sc.faults, sc.duration = [], duration
    sc.expect.emergency, sc.expect.no_shift_in_emergency = None, False
    return run_scenario(sc)


@pytest.mark.parametrize("path", FAULT_SCENARIOS, ids=[p.stem for p in FAULT_SCENARIOS])
def test_fault_scenario_shows_its_reaction(path: Path) -> None:
    res = _run(path)
    # an xfail scenario states what a sound gearbox does: the fault must make it fail
    assert res.verdict == ("xfail" if res.scenario.xfail else "pass"), res.failures


@pytest.mark.parametrize("cls", CLASSES)
def test_each_fault_class_changes_the_run(cls: str) -> None:
    """Every fault scenario of the class differs from the same manoeuvre without it."""
    paths = [p for p in FAULT_SCENARIOS if p.stem.startswith(cls)]
    assert paths, cls
    for path in paths:
        sc = load_scenario(path)
        if "tolerated" in sc.tags:
            continue
        faulted = _run(path).trace
        start = min(f.start for f in sc.faults)
        # same driver inputs as the nominal run?
        if sc.inputs["pedal"].value(5.0) != 0.3:
            nominal = run_scenario(_without_faults(path)).trace
        else:
            nominal = _nominal(sc.duration).trace
        t = faulted["t"]
        before, after = t < start, t > start + 1.0
        n = min(len(t), len(nominal["t"]))
        assert np.array_equal(faulted["w/OUT"][before[:n]], nominal["w/OUT"][:n][before[:n]])
        assert np.all(nominal["egs/emergency"] == 0.0)
        diff = np.abs(faulted["p/line"][:n] - nominal["p/line"][:n])[after[:n]]
        assert diff.max() > 1e5, path.stem  # the line pressure (at least) differs by > 1 bar


def _without_faults(path: Path):  # type: ignore[no-untyped-def]
    sc = load_scenario(path)
    sc.faults = []
    return sc


def test_sensor_faults_change_only_what_the_controller_reads() -> None:
    sc = load_scenario(ROOT / "scenarios" / "faults" / "sensor_turbine_noise.toml")
    sc.duration = 6.0
    noisy = run_scenario(sc).trace
    sc.faults = []
    clean = run_scenario(sc).trace
    cycles = np.arange(9, len(clean["t"]) - 1, 10)  # the samples at the controller's instants
    rpm = 30.0 / np.pi
    exact = clean["sensor/TurbineSpeed"][cycles] - clean["w/IN"][cycles] * rpm
    assert np.max(np.abs(exact)) < 1e-9  # without the fault: the true turbine speed
    off = noisy["sensor/TurbineSpeed"][cycles] - noisy["w/IN"][cycles] * rpm
    assert 12.0 < float(np.std(off)) < 18.0  # sigma 15 rpm


def test_same_seed_same_noise_other_seed_other_noise() -> None:
    sc = load_scenario(ROOT / "scenarios" / "faults" / "sensor_turbine_noise.toml")
    sc.duration = 3.0
    a = run_scenario(sc).trace["sensor/TurbineSpeed"]
    b = run_scenario(sc).trace["sensor/TurbineSpeed"]
    sc.seed = 8
    c = run_scenario(sc).trace["sensor/TurbineSpeed"]
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_same_seed_same_frame_loss_other_seed_other_loss() -> None:
    from gbtest.run.closed_loop import ClosedLoop, LoopOptions

    sc = load_scenario(ROOT / "scenarios" / "faults" / "can_frame_loss.toml")
    lost = []
    for seed in (3, 3, 4):
        loop = ClosedLoop(sc.network, sc.inputs, LoopOptions(faults=sc.faults, seed=seed))
        loop.run(3.0)
        assert loop.fault_bus is not None
        lost.append(loop.fault_bus.dropped)
    assert lost[0] == lost[1] and lost[0] != lost[2]
    sent = 3.0 / 0.01  # GBX_SENSORS every 10 ms
    assert 0.12 * sent < len(lost[0]) < 0.28 * sent  # 20 % of them


class _Recorder:
    reader = None

    def __init__(self) -> None:
        self.sent: list[object] = []

    def send(self, msg: object) -> None:
        self.sent.append(msg)

    def poll(self) -> None:
        return None

    def shutdown(self) -> None:
        return None


def test_fault_bus_corrupts_frames_as_catalogued() -> None:
    import can

    codec = Codec(ROOT / "reference" / "gearbox.dbc")
    frame = codec.frame("ENG_1")
    faults = [make_fault("can.wrong_crc", "ENG_1", 1.0, 2.0, 0),
              make_fault("can.frozen_counter", "ENG_1", 2.0, 3.0, 1),
              make_fault("can.wrong_length", "ENG_1", 3.0, 4.0, 2),
              make_fault("can.delay", "ENG_1", 4.0, 5.0, 3, delay_ms=25.0)]  # fmt: skip
    inj = Injection(faults, seed=1)
    inner = _Recorder()
    bus = FaultBus(inner, codec, faults, inj.rng)
    values = dict.fromkeys(frame.signals, 0.0)
    for k in range(600):
        t = 0.01 * k
        data = codec.encode("ENG_1", values, k)
        bus.send(can.Message(arbitration_id=frame.frame_id, data=data, timestamp=t))
    got = {round(m.timestamp, 2): codec.decode(m.arbitration_id, bytes(m.data))  # type: ignore[attr-defined]
           for m in inner.sent}  # fmt: skip
    assert all(d.crc_ok for t, d in got.items() if t < 1.0 or t >= 5.0)
    assert not any(d.crc_ok for t, d in got.items() if 1.0 <= t < 2.0)
    frozen = [d.counter for t, d in got.items() if 2.0 <= t < 3.0]
    assert len(set(frozen)) == 1 and all(d.crc_ok for t, d in got.items() if 2.0 <= t < 3.0)
    assert all(d.counter == -1 for t, d in got.items() if 3.0 <= t < 4.0)  # one byte short
    # sent from 4 s to 5 s, on the bus 25 ms later: off the 10 ms grid (the timestamp is
    # the release)
    off_grid = [m for m in inner.sent  # type: ignore[attr-defined]
                if abs(m.timestamp * 100 - round(m.timestamp * 100)) > 0.25]  # fmt: skip
    assert len(off_grid) == 100
    assert min(m.timestamp for m in off_grid) == pytest.approx(4.025)
    rng = rng_for(1, faults[0])
    assert isinstance(rng.random(), float)


def test_a_plant_fault_scenario_shows_its_reaction_on_the_acausal_model_too() -> None:
    res = run_scenario(
        load_scenario(ROOT / "scenarios" / "faults" / "mechanical_e_friction_loss.toml"), "acausal"
    )
    assert res.model == "acausal" and res.verdict == "pass", res.failures
