"""A second gearbox through the same code: the three-speed Simpson set of
tests/fixtures/simpson3/ (its own network, circuit, calibration and actuator signal table)
runs a closed-loop 1->2 upshift as `gbtest run` runs the 5HP24's: the virtual EGS over
python-can's virtual bus, the HIL I/O unit, the causal plant."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import can
import numpy as np
import pytest
from support import REFERENCE, ROOT
from typer.testing import CliRunner

from gbtest.can.actuators import load_actuators
from gbtest.can.dbc import Codec
from gbtest.cli import app
from gbtest.errors import InputError
from gbtest.faults.effects import Injection
from gbtest.hydraulics.circuit import load_circuit
from gbtest.run.io_unit import IoUnit
from gbtest.trace import load_trace

FIXTURE = ROOT / "tests" / "fixtures" / "simpson3"
SCENARIO = FIXTURE / "upshift_1_2.toml"
# tooth counts of the fixture's planetary sets (gearbox.toml: ratio = z_ring / z_sun)
Z_SUN, Z_RING_FRONT, Z_RING_REAR = 30, 72, 66


def simpson_ratios() -> dict[str, float]:
    """The Simpson set's ratios in closed form: front set (ring in, carrier out), rear set
    (ring out, carrier held in 1st), common sun (held in 2nd)."""
    k1, k2 = Fraction(Z_RING_FRONT, Z_SUN), Fraction(Z_RING_REAR, Z_SUN)
    return {"1": float((1 + k1 + k2) / k1), "2": float((1 + k1) / k1), "3": 1.0}


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("simpson3")
    res = CliRunner().invoke(app, ["run", str(SCENARIO), "--out", str(out)])
    assert res.exit_code == 0, res.stdout + res.stderr
    return out


def _entry(run: Path) -> dict:
    (entry,) = json.loads((run / "summary.json").read_text())["scenarios"]
    return entry


def test_the_upshift_runs_and_passes(run: Path) -> None:
    entry = _entry(run)
    assert entry["verdict"] == "pass", entry["failures"]
    assert entry["gear_sequence"] == ["N", "1", "2"]
    assert [(s["frm"], s["to"]) for s in entry["shifts"]] == [("1", "2")]
    assert set(entry["shifts"][0]["oncoming_peak_bar"]) == {"B1"}  # B1 fills, F1 lets go


def test_the_ratios_are_the_simpson_sets(run: Path) -> None:
    tr = load_trace(run / _entry(run)["trace"])
    closed_form = simpson_ratios()
    assert closed_form["1"] == pytest.approx(2.3333333, abs=1e-6)  # (1 + 2.4 + 2.2) / 2.4
    assert closed_form["2"] == pytest.approx(1.4166667, abs=1e-6)  # 3.4 / 2.4
    for gear in ("1", "2"):
        held = (tr["gear/actual"] == float(gear)) & (np.abs(tr["w/OUT"]) > 10.0)
        assert held.sum() > 300, f"gear {gear} held for {held.sum()} ms only"
        measured = tr["w/IN"][held] / tr["w/OUT"][held]
        np.testing.assert_allclose(measured, closed_form[gear], rtol=1e-9)


def test_the_controller_commanded_it_over_can(run: Path) -> None:
    tr = load_trace(run / _entry(run)["trace"])
    target = tr["egs/gear_target"]
    assert {0.0, 1.0, 2.0} <= set(np.unique(target)) <= {0.0, 1.0, 2.0}
    # the plant's actuator inputs are the Simpson's four EDS and one MV, nothing of the 5HP24
    inputs = {k for k in tr if k.startswith(("i/", "mv/"))}
    assert inputs == {"i/EDS1", "i/EDS2", "i/EDS3", "i/EDS4", "mv/MV1"}
    assert tr["mv/MV1"].max() == 1.0 and tr["mv/MV1"][-1] == 0.0  # 1st routes B2, 2nd B1
    # on the bus: the EGS's actuator frames of the shared DBC, the signals the Simpson's
    # table leaves out sent as 0
    act = load_actuators(FIXTURE / "actuators.toml")
    codec = Codec(act.dbc)
    seen = {"EGS_ACT_1": 0, "EGS_ACT_2": 0}
    blf = next((run / "can").glob("*.blf"))
    with can.BLFReader(str(blf)) as reader:
        for msg in reader:
            d = codec.decode(msg.arbitration_id, bytes(msg.data))
            if d is not None and d.name in seen:
                seen[d.name] += 1
                assert d.crc_ok
                assert d.signals.get("I_EDS5", 0.0) == 0.0
                assert d.signals.get("MV2", 0.0) == 0.0 and d.signals.get("MV3", 0.0) == 0.0
    assert min(seen.values()) > 500  # 100 Hz over 9 s


def test_the_report_plots_the_simpson_signals(run: Path) -> None:
    page = (run / "report.html").read_text()
    assert "p/B1" in page and "mode/C2" in page
    assert "p/TCC" not in page and "p/A" not in page


def test_a_table_of_another_gearbox_is_refused_a_line_per_entry() -> None:
    circuit = load_circuit(FIXTURE / "circuit.toml")
    other = load_actuators(REFERENCE / "egs" / "actuators.toml")
    with pytest.raises(InputError) as exc:
        IoUnit(circuit, Injection([]), None, other)
    lines = str(exc.value).splitlines()  # every error of the file, one line each
    circuit_file = "tests/fixtures/simpson3/circuit.toml"
    assert lines == [
        f"reference/egs/actuators.toml: eds.EDS5: expected an EDS of {circuit_file}",
        f"reference/egs/actuators.toml: mv.MV2: expected an MV of {circuit_file}",
        f"reference/egs/actuators.toml: mv.MV3: expected an MV of {circuit_file}",
    ]


def test_a_run_folder_reopened_keeps_its_gearbox(run: Path, tmp_path: Path) -> None:
    """`gbtest report` and `gbtest diff` take the signals of the file a scenario ran on (its
    summary entry's `network`), not the reference gearbox's."""
    assert _entry(run)["network"] == str(FIXTURE / "circuit.toml")
    (run / "report.html").unlink()
    res = CliRunner().invoke(app, ["report", str(run)])
    assert res.exit_code == 0, res.stdout + res.stderr
    page = (run / "report.html").read_text()
    assert "p/B1" in page and "p/A" not in page
    res = CliRunner().invoke(app, ["diff", str(run), str(run), "--json"])
    assert res.exit_code == 0, res.stdout + res.stderr
    scored = set(json.loads(res.stdout)["scenarios"]["simpson3_upshift_1_2"])
    assert {"p/B1", "p/B2", "w/engine", "w/OUT"} <= scored
    assert not scored & {"p/A", "p/E", "w/output"}


def test_the_egs_node_serves_another_gearbox(tmp_path: Path) -> None:
    args = ["egs", "--bus", "virtual:simpson_node", "--duration", "0.2"]
    res = CliRunner().invoke(app, [*args, "--circuit", str(FIXTURE / "circuit.toml")])
    assert res.exit_code == 0, res.stdout + res.stderr
    res = CliRunner().invoke(app, [*args, "--circuit", str(tmp_path / "none.toml")])
    assert res.exit_code == 2
    assert res.stderr.count("\n") == 1 and "none.toml" in res.stderr, res.stderr
