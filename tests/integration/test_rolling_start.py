"""A rolling start (scenario ``[initial] speed_kmh, gear``): consistent speeds, settled
hydraulics on both plant models, and the EGS taking the gear at power-on."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from support import ROOT, lossless_reference
from typer.testing import CliRunner

from gbtest.cli import app
from gbtest.egs.calibration import RPM, load_calibration
from gbtest.egs.controller import FAST_FILL, LOW_FILL, EgsController, Sensors
from gbtest.hydraulics.actuation import SELECTOR_CODE
from gbtest.hydraulics.circuit import load_circuit
from gbtest.mechanics.converter import TorqueConverter
from gbtest.mechanics.engine import Engine
from gbtest.mechanics.initial import InitialState, rolling_start
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.loads import SpringDamper
from gbtest.mechanics.network import Network
from gbtest.parameters import parse
from gbtest.paths import reference_file
from gbtest.plant.models import make_plant
from gbtest.run.runner import run_scenario
from gbtest.scenario.load import load_scenario
from gbtest.schema import read_toml
from gbtest.scoring.expectations import jerk
from gbtest.signals import Constant

# The closed forms below are a lossless driveline's: the tests run on the reference with its
# losses taken out (the losses' own balances: tests/unit/mechanics/test_energy.py, test_mesh.py)
CIRCUIT = lossless_reference(Path(tempfile.mkdtemp(prefix="gbtest-lossless-")))
# The 5HP24's published ratios (docs/mechanics.md §1.1), independent of the network file.
PUBLISHED_RATIOS = {"1": 3.571, "2": 2.200, "3": 1.505, "4": 1.000, "5": 0.804}
FINAL_DRIVE = 2.81
RADIUS = 0.315
# 4th gear, held as the EGS holds it: A (EDS2) and B (EDS5) channels full, C/D (EDS3) empty,
# line at about 11.5 bar (EDS1), lock-up open, every MV off.
IN_4TH = {
    "selector": Constant(SELECTOR_CODE["D"]),
    "i/EDS1": Constant(0.5),
    "i/EDS2": Constant(0.1),
    "i/EDS3": Constant(0.1),
    "i/EDS4": Constant(0.1),
    "i/EDS5": Constant(0.1),
    "pedal": Constant(0.2),
}


def _net(pedal: float = 0.0) -> Network:
    return load_network(load_circuit(CIRCUIT).mechanics, inputs={"pedal": Constant(pedal)})


def _parts(net: Network) -> tuple[Engine, TorqueConverter, SpringDamper]:
    engine = next(ld for ld in net.loads if isinstance(ld, Engine))
    conv = next(ld for ld in net.loads if isinstance(ld, TorqueConverter))
    spring = next(ld for ld in net.loads if isinstance(ld, SpringDamper))
    return engine, conv, spring


def _rigid_body(net: Network, w: np.ndarray, v: float) -> tuple[float, float]:
    """Independent of the start's saddle-point solve, by power and kinetic energy: the
    vehicle's acceleration (m/s²) when everything behind the converter turns as one body
    driven by the turbine torque against the road load, and the torque the driveline
    spring then carries (N·m): the road load plus what accelerates the shafts behind it (the
    driven wheels, and the body they roll with)."""
    _, conv, _ = _parts(net)
    veh = read_toml(reference_file("powertrain", "e39_540i.toml"), None)["vehicle"][0]
    m, r = veh["mass"], veh["radius"]
    rho = veh.get("rho_air", 1.2)  # kg/m³, the vehicle's default
    f_road = 0.5 * rho * veh["c_w"] * veh["A_f"] * v * v + veh["f_r"] * m * 9.80665
    ww, wt = w[net.index["wheels"]], w[net.index["turbine"]]
    t_turbine = conv.torques(float(w[net.index["impeller"]]), float(wt))[1]
    engine_side = {net.index["engine"]}
    J = net.J()
    j_total = sum(J[i] * (w[i] / ww) ** 2 for i in range(net.n) if i not in engine_side)
    alpha = (t_turbine * wt / ww - f_road * r) / j_total
    behind = J[net.index["wheels"]] + J[net.index["body"]]
    return alpha * r, f_road * r + behind * alpha


@pytest.mark.parametrize(
    ("gear", "pedal"),
    # coasting in 1st needs the brake F beside the freewheel: see the test after this one
    [(g, p) for g in ("1", "2", "3", "4", "5") for p in (0.0, 0.3) if (g, p) != ("1", 0.0)],
)
def test_a_rolling_start_is_in_gear_and_in_steady_slip(gear: str, pedal: float) -> None:
    net = _net(pedal)
    engine, conv, spring = _parts(net)
    v = 60 / 3.6
    rs = rolling_start(net, InitialState(v, gear))
    w = {name: float(rs.w[i]) for name, i in net.index.items()}
    assert w["wheels"] == pytest.approx(v / RADIUS, rel=1e-12)
    assert w["axle"] == pytest.approx(w["wheels"], rel=1e-12)
    assert w["OUT"] == pytest.approx(FINAL_DRIVE * w["axle"], rel=1e-12)
    assert w["IN"] / w["OUT"] == pytest.approx(PUBLISHED_RATIOS[gear], abs=5e-4)
    for k in rs.stuck:
        e = net.friction[k]
        assert abs(e.w_rel(rs.w.tolist())) < 1e-9, e.name
    # the engine's torque at the pedal is what the converter takes at that slip
    t_engine = engine.torque_at(w["engine"], pedal, 1e9)[0]
    t_impeller = conv.torques(w["impeller"], w["turbine"])[0]
    assert t_engine == pytest.approx(t_impeller, abs=1e-6)
    assert (w["engine"] > w["turbine"]) == (pedal > 0.0)  # driving or coasting
    # the driveline spring is wound to the torque it carries as the car accelerates
    _, t_spring = _rigid_body(net, rs.w, v)
    wound = spring.c * (rs.phi[spring.b] - rs.phi[spring.a] - spring.phi_rel0)
    assert -wound == pytest.approx(t_spring, rel=1e-6)


def test_coasting_in_first_needs_the_brake_beside_the_freewheel() -> None:
    net = _net(0.0)
    f = net.element_index("F")
    state = InitialState(40 / 3.6, "1")
    with pytest.raises(ValueError, match="freewheel FF of gear 1 would overrun"):
        rolling_start(net, state, applied=set())
    held = rolling_start(net, state, applied={f})  # brake F applied: it takes the coast torque
    assert held.w[net.index["engine"]] < held.w[net.index["turbine"]]  # engine braking
    assert rolling_start(_net(0.3), state, applied=set()).engine_rpm > 0.0  # driving: FF locks


def test_a_closed_lock_up_clutch_couples_engine_and_turbine() -> None:
    net = _net(0.2)
    rs = rolling_start(net, InitialState(100 / 3.6, "4"), lockup=True)
    assert rs.w[net.index["engine"]] == pytest.approx(rs.w[net.index["turbine"]], rel=1e-12)
    assert net.element_index("TCC") in rs.stuck
    _, _, spring = _parts(net)
    assert spring.c * (rs.phi[spring.b] - rs.phi[spring.a]) < 0.0  # the engine drives


def test_a_pedal_the_converter_cannot_hold_is_refused() -> None:
    """Without a rev limiter the engine would run away: refused. With it, the engine runs on
    the limiter, its torque cut (to drag past the cut, the turbine pushing it there)."""
    mechanics = load_circuit(CIRCUIT).mechanics
    unlimited = load_network(
        mechanics, {"pedal": Constant(1.0)}, parse({"network.engine.*.rev_limit_rpm": 1e5}, "t")
    )
    with pytest.raises(ValueError, match="at 100 % pedal the engine would run past the 6500"):
        rolling_start(unlimited, InitialState(76 / 3.6, "1"))
    limited = rolling_start(_net(1.0), InitialState(76 / 3.6, "1"))
    engine, _, _ = _parts(_net(1.0))
    w_e = float(limited.w[engine.shaft])
    assert w_e > engine.w_cut - engine.w_band
    cut = engine.torque_at(w_e, 1.0, 1e9)[0]
    assert cut < engine.full_load(w_e) and cut == pytest.approx(
        engine.drag(w_e)
        + max(0.0, (engine.w_cut - w_e) / engine.w_band)
        * (engine.full_load(w_e) - engine.drag(w_e))
    )


def test_neutral_and_low_speeds() -> None:
    net = _net()
    idle = 650.0 * RPM
    n = rolling_start(net, InitialState(50 / 3.6, "N"))
    assert n.w[net.index["engine"]] == pytest.approx(idle)
    assert n.w[net.index["turbine"]] == pytest.approx(idle)  # nothing loads it in N
    _, _, spring = _parts(net)
    # no drive: the spring only slows the output side of the gearbox with the wheels
    assert abs(spring.c * (n.phi[spring.b] - n.phi[spring.a])) < 2.0
    slow = rolling_start(net, InitialState(5 / 3.6, "5"))
    # the converter slips: the idling engine sags under its load, the governor holds it
    assert 0.9 * idle < slow.w[net.index["engine"]] < idle
    assert slow.w[net.index["turbine"]] < 0.2 * idle
    r = rolling_start(net, InitialState(5 / 3.6, "R"))
    assert r.w[net.index["wheels"]] < 0.0  # backwards


def test_a_speed_the_engine_cannot_reach_is_refused() -> None:
    with pytest.raises(ValueError, match="turns the engine at 12676 rpm"):
        rolling_start(_net(), InitialState(150 / 3.6, "1"))


@pytest.mark.parametrize("model", ["causal", "acausal"])
def test_both_models_start_in_gear_with_the_hydraulics_settled(model: str) -> None:
    plant = make_plant(model, CIRCUIT, IN_4TH)
    v = 100 / 3.6
    plant.start(InitialState(v, "4"))
    check = plant.settle()
    assert check.open == [] and check.extra == []  # the inputs apply A and B, and no other
    tr = plant.run(0.5)
    line = tr["p/line"][0]
    assert line > 10e5
    for c in ("A", "B"):  # engaged at line pressure from the first instant ...
        assert tr[f"p/{c}"][0] == pytest.approx(line, abs=0.05e5)
        # ... and settled: nothing left to fill
        assert abs(tr[f"p/{c}"][-1] - tr[f"p/{c}"][0]) < 0.05e5
    for c in ("C", "D", "E"):
        assert abs(tr[f"p/{c}"][0]) < 0.01e5
    assert np.all(tr["gear/actual"] == 4.0)
    assert tr["v/vehicle"][0] == pytest.approx(v, rel=1e-3)
    # steady from the start: the acceleration is the rigid body's, and stays
    w0 = np.array([tr[f"w/{s.name}"][0] for s in plant.net.shafts])
    a0, _ = _rigid_body(plant.net, w0, v)
    a = tr["a/vehicle"]
    assert a[0] == pytest.approx(a0, abs=0.01)
    assert float(np.ptp(a[tr["t"] < 0.3])) < 0.01  # m/s²
    assert float(np.ptp(tr["w/engine"][tr["t"] < 0.3])) < 0.5  # rad/s


def test_the_two_models_start_alike() -> None:
    first = {}
    for model in ("causal", "acausal"):
        plant = make_plant(model, CIRCUIT, IN_4TH)
        plant.start(InitialState(100 / 3.6, "4"))
        plant.settle()
        first[model] = plant.run(0.2)
    for name in ("p/A", "p/B", "p/line"):
        assert abs(first["causal"][name][-1] - first["acausal"][name][-1]) < 0.3e5, name
    for name in ("w/engine", "w/IN"):
        assert first["causal"][name][-1] == pytest.approx(first["acausal"][name][-1], rel=2e-3)


def test_a_plant_starts_only_before_its_first_step() -> None:
    plant = make_plant("causal", CIRCUIT, IN_4TH)
    plant.run(0.01)
    with pytest.raises(ValueError, match="starts at t = 0"):
        plant.start(InitialState(10.0, "4"))


def test_the_egs_takes_the_gear_it_sees_at_power_on() -> None:
    cal = load_calibration(reference_file("egs", "calibration.toml"))
    w_out = 2000 * RPM

    def first(turbine: float, out: float, selector: str = "D") -> str:
        """The gear the EGS holds after its first cycle, and a garage shift if it starts one."""
        ctrl = EgsController(cal)
        s = Sensors(turbine_speed=turbine, output_speed=out, selector=selector, valid=True)
        s.pedal = 0.6  # between the shift lines at this output speed: no shift by the map
        ctrl.step(0.0, s)
        garage = ctrl.shift is not None and ctrl.shift.kind == "garage"
        return f"{ctrl.gear}->{ctrl.shift.to}" if garage and ctrl.shift else ctrl.gear

    assert first(cal.ratio["3"] * w_out, w_out) == "3"
    assert first(1.03 * cal.ratio["2"] * w_out, w_out) == "2"  # within the tolerance
    assert first(1.3 * w_out, w_out) == "N->1"  # no gear's ratio: a garage shift, as at rest
    assert first(0.0, 0.0) == "N->1"  # standing: at rest
    assert first(cal.ratio["3"] * w_out, w_out, "N") == "N"


def test_the_egs_holds_a_recognised_gear_before_the_map_may_shift() -> None:
    """Its first commands hold the gear, so the plant does not settle under a fast fill."""
    cal = load_calibration(reference_file("egs", "calibration.toml"))
    ctrl = EgsController(cal)
    w_out = 3000 * RPM  # far above the 3-4 line
    s = Sensors(turbine_speed=cal.ratio["3"] * w_out, output_speed=w_out, selector="D")
    s.valid = True
    hold = cal.startup["hold_s"]
    for k in range(int(hold / 0.01)):
        ctrl.step(0.01 * k, s)
        assert ctrl.gear == "3" and ctrl.shift is None
    ctrl.step(hold + 0.01, s)
    assert ctrl.shift is not None and ctrl.shift.to == "4"


def test_the_off_going_element_holds_through_the_fill() -> None:
    """Regression: the off-going element was dumped at the start of the fill, so the engine
    flared before the on-coming element could take the torque."""
    cal = load_calibration(reference_file("egs", "calibration.toml"))
    ctrl = EgsController(cal)
    ctrl.gear = ctrl.last_selector = "4"
    ctrl.last_selector, ctrl.awake = "D", True
    w_out = 3000 * RPM  # above the 4-5 line
    s = Sensors(turbine_speed=w_out, output_speed=w_out, selector="D", pedal=0.1, valid=True)
    full = cal.hw["line_max_bar"] + 1.0
    seen = set()
    for k in range(30):
        ctrl.step(0.01 * k, s)
        sh = ctrl.shift
        if sh is not None and sh.phase in (FAST_FILL, LOW_FILL):
            seen.add(sh.phase)
            assert sh.off == "A" and sh.p_off == full
    assert seen == {FAST_FILL, LOW_FILL}


def _scenario(tmp_path: Path, initial: str, extra: str = "", inputs: str = "") -> Path:
    text = f"""
[scenario]
name = "rolling"
model = "causal"
controller = "virtual"
duration = 2.0

[initial]
{initial}

[inputs]
selector = "D"
pedal = 0.2
{inputs}

[expect]
{extra}
"""
    path = tmp_path / "rolling.toml"
    path.write_text(text)
    return path


def test_a_closed_loop_run_starts_in_the_gear_without_a_shift(tmp_path: Path) -> None:
    path = _scenario(tmp_path, 'speed_kmh = 100.0\ngear = "5"', 'gear_sequence = ["5"]')
    res = run_scenario(load_scenario(path))
    assert res.verdict == "pass", res.failures
    tr = res.trace
    assert tr["egs/gear_actual"][0] == 5.0  # from the first controller cycle
    assert np.all(tr["gear/actual"] == 5.0)
    # No jolt until the lock-up closes (0.45 s): the converter starts in steady slip and the
    # driveline wound up. A start with the converter at zero slip gave 3.5 m/s³ (filtered,
    # as scored), one with empty cylinders 18 m/s³; a gentle shift gives 5-15.
    early = tr["t"] < 0.3
    assert float(np.max(np.abs(jerk(tr["t"], tr["a/vehicle"])[early]))) < 0.1


def test_an_open_loop_start_whose_inputs_do_not_apply_the_gear_is_refused(
    tmp_path: Path,
) -> None:
    text = (ROOT / "scenarios" / "paper_n12.toml").read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith("selector")]
    text = "\n".join(lines).replace("[inputs]", '[inputs]\nselector = "D"')
    path = tmp_path / "open.toml"
    path.write_text(text + '\n[initial]\nspeed_kmh = 60.0\ngear = "4"\n')
    res = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "out")])
    assert res.exit_code != 0
    err = [ln for ln in res.stderr.splitlines() if ln.startswith("gbtest: error:")]
    assert len(err) == 1 and "initial.gear: the inputs at t = 0 leave" in err[0], res.stderr
    assert "Traceback" not in res.stdout + res.stderr


def test_the_reference_engages_a_brake_applied_between_events() -> None:
    """Regression: a held input that steps at the start of a segment was no time event, so
    the acausal plant never engaged a brake applied while nothing else happened."""
    inputs = {"selector": Constant(SELECTOR_CODE["N"])}
    plant = make_plant("acausal", CIRCUIT, inputs, closed_loop=True)
    plant.start(InitialState(50 / 3.6, "N"))
    plant.settle()
    for k in range(40):
        plant.advance((k + 1) * 0.01, {"brake": 0.0 if k < 20 else 0.3})
    tr = plant.trace()
    late = tr["t"] > 0.25
    assert np.all(tr["mode/service_brake"][late] != 2.0)  # not free
    assert float(np.mean(tr["a/vehicle"][late])) < -2.0
    assert math.isfinite(float(tr["a/vehicle"][-1]))


def test_compare_runs_a_closed_loop_scenario_with_its_controller(tmp_path: Path) -> None:
    """`gbtest compare` on a closed-loop rolling start: both models with the virtual EGS
    (before, it drove the plants open loop with no commands: hydraulic 4th at full line)."""
    from gbtest.session.compare import compare_models

    path = _scenario(tmp_path, 'speed_kmh = 100.0\ngear = "5"')
    res = compare_models(load_scenario(path))
    for model in ("causal", "acausal"):
        tr = res["traces"][model]
        assert np.all(tr["egs/gear_actual"] == 5.0)
        assert tr["p/B"][100] == pytest.approx(tr["p/line"][100], abs=0.05e5)
    devs = res["deviations"]
    for name in ("p/B", "p/D", "p/line", "w/engine", "a/vehicle"):
        assert devs[name].tube_ok, (name, devs[name].violations)


def test_open_loop_inputs_that_apply_another_element_are_refused(tmp_path: Path) -> None:
    """4th with D applied too (EDS3 full): A, B and D would tie the gearbox up."""
    plant = make_plant("causal", CIRCUIT, {**IN_4TH, "i/EDS3": Constant(0.9)})
    plant.start(InitialState(100 / 3.6, "4"))
    check = plant.settle()
    assert check.open == [] and "D" in check.extra


def test_a_controller_that_never_answers_the_rolling_start_is_silent(tmp_path: Path) -> None:
    path = _scenario(tmp_path, 'speed_kmh = 100.0\ngear = "5"')
    args = ["run", str(path), "--controller", "hardware", "--bus", "virtual:nobody-home"]
    res = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "out")])
    assert res.exit_code == 3, res.stdout + res.stderr
    assert "did not answer within 2 s of power-on" in res.stderr
