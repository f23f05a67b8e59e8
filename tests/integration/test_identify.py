"""``gbtest identify`` on synthetic recordings with a known truth: the plant recorded with
parameters changed by 20-30 % from the files', only the car's signals kept, with sensor noise
and the CAN signals' quantisation; the fit must find the truth within the intervals it
reports, and say what the signals cannot tell."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from support import ROOT

from gbtest.hydraulics.circuit import load_circuit
from gbtest.identify.recording import load_recording
from gbtest.identify.synthetic import synthetic_recording
from gbtest.scenario.load import load_scenario
from gbtest.trace import load_trace, save_trace
from gbtest.trace_mf4 import save_mf4

PAPER = ROOT / "scenarios" / "paper_n12.toml"
# the files' values: stroke 2.0 mm, cgeo 0.64 (the torque per normal force and friction
# coefficient: what the speeds see of the friction), EDS lag 8 ms, seal leakage 2e-12
TRUTH = {
    "circuit.cylinder.E.stroke": 2.4e-3,  # +20 %: the fill volume
    "network.brake.E.cgeo": 0.512,  # -20 %
    "circuit.eds.EDS5.tau": 0.010,  # +25 %
    "circuit.cylinder.E.leakage": 2.6e-12,  # +30 %
}


def _recording(path: Path, seed: int) -> Path:
    return save_trace(path, synthetic_recording(load_scenario(PAPER), TRUTH, seed))


def _identify(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gbtest", "identify", *args],
        capture_output=True, text=True, cwd=cwd, timeout=600,
    )  # fmt: skip


@pytest.fixture(scope="module")
def identified(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    tmp = tmp_path_factory.mktemp("identify")
    rec, other = _recording(tmp / "bench.npz", 1), _recording(tmp / "second.npz", 7)
    out = tmp / "out"
    done = _identify(
        str(rec), "--scenario", str(PAPER), "--fit", ",".join(TRUTH), "-j", "2",
        "--validate", str(other), "--out", str(out), cwd=tmp,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return out, json.loads((out / "identify.json").read_text())


def test_the_truth_lies_within_the_reported_intervals(identified: tuple[Path, dict]) -> None:
    _, res = identified
    for row in res["estimates"]:
        truth = TRUTH[row["path"]]
        assert abs(row["estimate"] - truth) <= row["interval_95"], row


def test_the_intervals_of_what_the_speeds_see_are_tight(identified: tuple[Path, dict]) -> None:
    """The fill volume sets when the turbine speed starts to fall, the friction how fast it
    falls: both to about 1 % (95 %) from a 5 s recording."""
    _, res = identified
    rel = {r["path"]: r["interval_95"] / abs(r["estimate"]) for r in res["estimates"]}
    assert rel["circuit.cylinder.E.stroke"] < 0.01, rel
    assert rel["network.brake.E.cgeo"] < 0.05, rel


def test_what_the_signals_cannot_tell_is_said(identified: tuple[Path, dict]) -> None:
    """The seal leakage of E moves nothing the car measures over a 0.2 s fill (about 0.1 % of
    the fill flow): it must come out as not determined, not as a false precision."""
    _, res = identified
    notes = " ".join(res["notes"])
    assert "circuit.cylinder.E.leakage is not determined" in notes
    leak = next(r for r in res["estimates"] if r["path"] == "circuit.cylinder.E.leakage")
    assert leak["interval_95"] > 0.5 * leak["estimate"]


def test_the_fitted_plant_holds_on_a_recording_it_did_not_see(
    identified: tuple[Path, dict],
) -> None:
    _, res = identified
    for s in ("w/IN", "w/OUT", "w/engine"):
        v = res["validation"]["rms"][s]
        # down to the sensor noise (0.05 rad/s) from several times it
        assert v["fitted"] < 0.06 < v["nominal"], (s, v)


def test_the_fit_holds_on_the_acausal_reference_too(identified: tuple[Path, dict]) -> None:
    """Fitted on the causal model, the values bring the other formulation nearer the
    recording as well: they describe the gearbox, not one model's approximations."""
    _, res = identified
    check = res["reference_check"]
    assert check["model"] == "acausal"
    rms = check["rms"]["w/IN"]
    assert rms["fitted"] < 0.5 * rms["nominal"], rms


def test_the_parameter_file_is_an_override_a_scenario_takes(
    identified: tuple[Path, dict], tmp_path: Path
) -> None:
    out, _ = identified
    table = tomllib.loads((out / "parameters.toml").read_text())["parameters"]
    assert set(table) == set(TRUTH)
    assert "<svg" in (out / "identify.html").read_text()
    text = PAPER.read_text(encoding="utf-8").replace(
        'circuit = "hydraulics/zf5hp24.toml"',
        f'circuit = "{(ROOT / "reference" / "hydraulics" / "zf5hp24.toml").as_posix()}"',
    )
    scenario = tmp_path / "fitted.toml"
    scenario.write_text(text + "\n" + (out / "parameters.toml").read_text(), encoding="utf-8")
    sc = load_scenario(scenario)
    assert sc.parameters.as_dict() == table


def test_a_path_or_signal_it_cannot_use_is_one_line(tmp_path: Path) -> None:
    rec = tmp_path / "r.npz"
    save_trace(rec, {"t": np.arange(1, 11) * 1e-3, "w/turbine": np.zeros(10)})
    bad = _identify(str(rec), "--scenario", str(PAPER), "--fit", "circuit.cylinder.E.strok",
                    cwd=tmp_path)  # fmt: skip
    assert bad.returncode == 2
    assert "did you mean stroke?" in bad.stderr and "Traceback" not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
    bad = _identify(str(rec), "--scenario", str(PAPER), "--fit", "circuit.cylinder.E.stroke",
                    "--signals", "p/E", cwd=tmp_path)  # fmt: skip
    assert bad.returncode == 2 and "no such signal" in bad.stderr, bad.stderr
    bad = _identify(str(tmp_path / "none.blf"), "--scenario", str(PAPER), "--fit",
                    "circuit.cylinder.E.stroke", cwd=tmp_path)  # fmt: skip
    assert bad.returncode == 2 and "no such recording" in bad.stderr, bad.stderr
    back = tmp_path / "back.npz"  # a trace whose clock goes back: one line, the row named
    save_trace(back, {"t": np.array([1e-3, 2e-3, 2e-3, 3e-3]), "w/turbine": np.zeros(4)})
    bad = _identify(str(back), "--scenario", str(PAPER), "--fit", "circuit.cylinder.E.stroke",
                    cwd=tmp_path)  # fmt: skip
    assert bad.returncode == 2 and "instants that rise; row 2" in bad.stderr, bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
    (tmp_path / "junk.blf").write_bytes(b"not a log")
    bad = _identify(str(tmp_path / "junk.blf"), "--scenario", str(PAPER), "--fit",
                    "circuit.cylinder.E.stroke", cwd=tmp_path)  # fmt: skip
    assert bad.returncode == 2 and "not a readable CAN log" in bad.stderr, bad.stderr


def test_gbtest_run_takes_the_parameter_file_over_every_scenario(
    identified: tuple[Path, dict], tmp_path: Path
) -> None:
    out, res = identified
    stroke = next(r["estimate"] for r in res["estimates"] if "stroke" in r["path"])
    runs = {}
    for name, extra in (
        ("nominal", []),
        ("fitted", ["--parameters", str(out / "parameters.toml")]),
    ):
        done = subprocess.run(
            [sys.executable, "-m", "gbtest", "run", str(PAPER), "--out", str(tmp_path / name),
             *extra],
            capture_output=True, text=True, cwd=tmp_path, timeout=300,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        runs[name] = load_trace(tmp_path / name / "traces" / "paper_n12.npz")
    t = runs["nominal"]["t"]
    # E's piston reaches the pack later, at the fitted stroke
    x_nominal, x_fitted = runs["nominal"]["x/E"], runs["fitted"]["x/E"]
    reach = [float(t[np.flatnonzero((t > 3.0) & (x >= s))[0]]) for x, s in
             ((x_nominal, 2.0e-3), (x_fitted, stroke))]  # fmt: skip
    assert reach[1] > reach[0] + 0.02, reach
    bad = tmp_path / "bad.toml"
    bad.write_text('[parameters]\n"circuit.cylinder.E.strok" = 1.0\n')
    done = subprocess.run(
        [sys.executable, "-m", "gbtest", "run", str(PAPER), "--parameters", str(bad), "--out",
         str(tmp_path / "bad")], capture_output=True, text=True, cwd=tmp_path, timeout=300,
    )  # fmt: skip
    assert done.returncode == 2 and "did you mean stroke?" in done.stdout + done.stderr


def test_a_closed_loop_can_log_is_a_recording(tmp_path: Path) -> None:
    """A closed-loop run with E's stroke and friction changed, recorded as the bus saw it
    (BLF and ASC: the sensor frames every 10 ms at 0.25 rpm per bit, the controller's
    actuator frames): decoded with the DBC, its commands replayed, both found within their
    intervals."""
    truth = {"circuit.cylinder.E.stroke": 2.4e-3, "network.brake.E.cgeo": 0.512}
    (tmp_path / "truth.toml").write_text(
        "[parameters]\n" + "".join(f'"{k}" = {v!r}\n' for k, v in truth.items())
    )
    closed = ROOT / "scenarios" / "paper_n12_closed_loop.toml"
    run = subprocess.run(
        [sys.executable, "-m", "gbtest", "run", str(closed), "--parameters", "truth.toml",
         "--can-log", "both", "--out", "run"],
        capture_output=True, text=True, cwd=tmp_path, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    blf, asc = (tmp_path / "run" / "can" / f"paper_n12_closed_loop.{s}" for s in ("blf", "asc"))
    circuit = load_circuit(load_scenario(closed).network)
    a, b = load_recording(blf, circuit), load_recording(asc, circuit)
    assert set(a.signals) == set(b.signals) >= {"w/IN", "w/OUT", "i/EDS5", "in/T/request"}
    for k in a.signals:
        np.testing.assert_allclose(a.signals[k], b.signals[k], atol=1e-9, err_msg=k)
    done = _identify(str(blf), "--scenario", str(closed), "--fit", ",".join(truth),
                     "--check-model", "none", "--out", "id", cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    res = json.loads((tmp_path / "id" / "identify.json").read_text())
    for row in res["estimates"]:
        assert abs(row["estimate"] - truth[row["path"]]) <= row["interval_95"], row
        assert row["interval_95"] < 0.01 * row["estimate"], row


def test_an_mf4_recording_reads_as_its_npz(tmp_path: Path) -> None:
    """A bench logger's MF4 with gbtest's channel names is the same recording."""
    trace = synthetic_recording(load_scenario(PAPER), TRUTH, 3)
    circuit = load_circuit(load_scenario(PAPER).network)
    a = load_recording(save_trace(tmp_path / "r.npz", trace), circuit)
    b = load_recording(save_mf4(tmp_path / "r.mf4", trace, {}), circuit)
    assert set(a.signals) == set(b.signals)
    np.testing.assert_array_equal(a.t, b.t)
    for k in a.signals:
        np.testing.assert_array_equal(a.signals[k], b.signals[k], err_msg=k)


def test_a_fit_on_a_cluster_is_the_fit_in_worker_processes(tmp_path: Path) -> None:
    rec = _recording(tmp_path / "bench.npz", 3)
    estimates = []
    for where in (["-j", "2"], ["--cluster", "local", "--workers", "2"]):
        out = tmp_path / where[0].strip("-")
        done = _identify(
            str(rec), "--scenario", str(PAPER), "--fit", "circuit.cylinder.E.stroke",
            "--check-model", "none", "--out", str(out), *where, cwd=tmp_path,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        res = json.loads((out / "identify.json").read_text())
        estimates.append([(r["estimate"], r["interval_95"]) for r in res["estimates"]])
    assert estimates[0] == estimates[1]  # the same plant runs, wherever they ran
    bad = _identify(str(rec), "--scenario", str(PAPER), "--fit", "circuit.cylinder.E.stroke",
                    "--cluster", "localhost:8786", cwd=tmp_path)  # fmt: skip
    assert bad.returncode != 0 and "Traceback" not in bad.stderr
    assert "--cluster: 'localhost:8786': expected tcp://HOST:PORT or local" in bad.stderr
