"""Vehicle-level figures of the reference car (``gbtest bench vehicle``): what the plant does
at the road, printed beside what the real E39 540i does (docs/hydraulics.md §4, issue 14).

Every manoeuvre is a closed loop with the virtual EGS on the causal model, as a scenario
runs; the line-pressure offset compares the two formulations open loop on ``paper_n12``; the
fill times and the converter stall are open loop (``gbtest.bench.oil``).
Figures, never asserted: the tests check the physics behind them (tests/unit/test_tyre.py,
tests/unit/test_limiters.py).
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np

from gbtest.bench.oil import EGS52_HIGH_FILL_MS, fill_time, first_gear_stall, stall_balance
from gbtest.hydraulics.actuation import SELECTOR_CODE
from gbtest.hydraulics.circuit import Circuit, load_circuit
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.initial import InitialState
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.network import Network
from gbtest.parameters import vehicle as vehicle_parameters
from gbtest.plant.base import plant_inputs, road_of
from gbtest.plant.models import make_plant
from gbtest.run.closed_loop import ClosedLoop, LoopOptions
from gbtest.scenario.load import load_scenario
from gbtest.schema import Json
from gbtest.signals import Constant, Signal, Table
from gbtest.trace import Trace

ROOT = Path(__file__).resolve().parents[2]
CIRCUIT = ROOT / "reference" / "hydraulics" / "zf5hp24.toml"
G = 9.80665
KMH = 1.0 / 3.6
DRIVE = SELECTOR_CODE["D"]

# The real car (docs/hydraulics.md §4 and issue 14): what each figure is compared with.
REAL = {
    "peak_accel_g": "0.55-0.7 g (rear tyres, load transfer)",
    "zero_100_s": "6.2-6.9 s (automatic, [S63][S69])",
    "top_speed_kmh": "250 km/h (limited)",
    "line_offset_bar": "< 0.05 bar",
    "stall_oil_warming_k_per_s": "[E] 2-4 K/s: a stall test is kept to a few seconds",
    "stall_energy_residual": "engine work = heat into the oil (the stall's only sink)",
}


# the brake pedal's share that holds the car in D at idle (creep about 0.7 kN·m at the
# wheels against 4 kN·m of brakes) [E]
HOLD_BRAKE = 0.3


def _loop(
    inputs: dict[str, Signal],
    duration: float,
    initial: InitialState | None = None,
    vehicle: dict[str, float] | None = None,
) -> Trace:
    opts = LoopOptions(initial=initial, parameters=vehicle_parameters(vehicle))
    loop = ClosedLoop(CIRCUIT, inputs, opts)
    try:
        return loop.run(duration)
    finally:
        loop.close()


def _crossing(t: np.ndarray, x: np.ndarray, level: float) -> float:
    """The first instant x reaches level (linear between samples), NaN if it never does."""
    i = int(np.argmax(x >= level))
    if x[i] < level:
        return math.nan
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - x[i - 1]) * (t[i] - t[i - 1]) / (x[i] - x[i - 1]))


def _mean_peak(t: np.ndarray, a: np.ndarray, window_s: float = 0.1) -> float:
    """The largest mean of a over a sliding window (what an accelerometer's 10 Hz filter
    shows, without the driveline's shuffle spikes)."""
    n = max(1, round(window_s / float(t[1] - t[0])))
    c = np.concatenate(([0.0], np.cumsum(a)))
    return float(np.max((c[n:] - c[:-n]) / n))


def launch(friction: float | None = None, pedal: float = 1.0) -> Json:
    """From rest: lever to D at 0.5 s with the foot on the brake, which leaves it as the
    pedal goes down at 2 s; 12 s. A 0-100 is timed from standstill: without the brake the
    car creeps to 2.5 km/h in D before the pedal and the time comes out 0.1 s short."""
    t_pedal = 2.0
    inputs: dict[str, Signal] = {
        "selector": Table([0.0, 0.5, 0.5], [SELECTOR_CODE["N"]] * 2 + [DRIVE]),
        "pedal": Table([0.0, t_pedal, t_pedal], [0.0, 0.0, pedal]),
        "brake": Table([0.0, t_pedal, t_pedal], [HOLD_BRAKE, HOLD_BRAKE, 0.0]),
    }
    if friction is not None:
        inputs["road/friction"] = Constant(friction)
    tr = _loop(inputs, 12.0)
    t, v, a = tr["t"], tr["v/vehicle"], tr["a/vehicle"]
    out: Json = {
        "peak_accel_g": float(np.max(a)) / G,
        "peak_accel_100ms_g": _mean_peak(t, a) / G,
        "zero_100_s": _crossing(t, v, 100.0 * KMH) - t_pedal,
    }
    if "v/wheel_slip" in tr:
        out["max_wheel_slip_mps"] = float(np.max(tr["v/wheel_slip"]))
    return out


@cache
def _circuit() -> Circuit:
    return load_circuit(CIRCUIT)


@cache
def _net() -> Network:
    """The reference car's drivetrain, read once (no plant: nothing to pack or compile)."""
    return load_network(_circuit().mechanics)


def _top_gear() -> str:
    gb = gearbox_of(_net())
    forward = [g for g in gb.gears if not gb.gears[g].neutral and gb.ratio(g) > 0.0]
    return min(forward, key=gb.ratio)


def elasticity() -> Json:
    """80-120 km/h: a rolling start at 80 km/h in top gear at 20 % pedal, kickdown at 1 s."""
    inputs: dict[str, Signal] = {
        "selector": Constant(DRIVE),
        "pedal": Table([0.0, 1.0, 1.0], [0.2, 0.2, 1.0]),
    }
    tr = _loop(inputs, 12.0, InitialState(80.0 * KMH, _top_gear()))
    return {"kickdown_80_120_s": _crossing(tr["t"], tr["v/vehicle"], 120.0 * KMH) - 1.0}


def top_speed(limited: bool = True) -> float:
    """The speed full pedal holds after a minute from 230 km/h in top gear, km/h (without the
    limiter: with it set to 1000 km/h)."""
    inputs: dict[str, Signal] = {"selector": Constant(DRIVE), "pedal": Constant(1.0)}
    vehicle = {} if limited else {"speed_limit_kmh": 1000.0}
    tr = _loop(inputs, 60.0, InitialState(230.0 * KMH, _top_gear()), vehicle)
    return float(np.mean(tr["v/vehicle"][-2000:])) / KMH


def line_offset(scenario: Path = ROOT / "scenarios" / "paper_n12.toml") -> Json:
    """Causal minus acausal line pressure of an open-loop scenario outside the load-effect
    windows: where no piston of the acausal reference moves (faster than 0.1 mm/s: an element
    filling draws on the line, which only the reference feels) and its line is steady (rate
    below 1 bar/s), each for 50 ms either side. Median and 95th percentile of |offset|."""
    sc = load_scenario(scenario)
    traces = [make_plant(m, sc.network, sc.inputs).run(sc.duration) for m in ("acausal", "causal")]
    ref = traces[0]
    t = ref["t"]
    pa = ref["p/line"]
    pc = np.interp(t, traces[1]["t"], traces[1]["p/line"])
    busy = np.abs(np.gradient(pa, t)) > 1e5
    for key in (k for k in ref if k.startswith("x/")):
        busy |= np.abs(np.gradient(ref[key], t)) > 1e-4
    n = round(0.05 / float(t[1] - t[0]))
    busy = np.convolve(busy, np.ones(2 * n + 1), mode="same") > 0
    d = (pc - pa)[~busy] / 1e5
    return {
        "line_offset_bar": float(np.median(d)),
        "line_offset_p95_bar": float(np.percentile(np.abs(d), 95)),
        "steady_share": float(np.mean(~busy)),
    }


FILL_TEMPS_C = (-20.0, 20.0, 80.0)


def fills(temps: tuple[float, ...] = FILL_TEMPS_C) -> Json:
    """Fill times (s) of the element 1st and 2nd share and of the one the 1-2 shift applies,
    on both formulations, at each oil temperature; beside each the EGS52 high-fill time of
    the element of the same duty (K1, B2) at the nearest temperature of its table."""
    circuit, net = _circuit(), _net()
    gb = gearbox_of(net)
    first, second = sorted(
        (g for g in gb.gears if not gb.gears[g].neutral and gb.ratio(g) > 0.0),
        key=gb.ratio, reverse=True,
    )[:2]  # fmt: skip
    cyl_of = {c.element: c.name for c in circuit.cylinders}
    one, two = set(gb.engaged(first)), set(gb.engaged(second))
    shared = next(cyl_of[e] for e in gb.engaged(first) if e in two and e in cyl_of)
    oncoming = next(cyl_of[e] for e in gb.engaged(second) if e not in one and e in cyl_of)
    out: Json = {}
    for cyl, egs52 in ((shared, "K1"), (oncoming, "B2")):
        table = EGS52_HIGH_FILL_MS[egs52]
        for temp in temps:
            for model in ("acausal", "causal"):
                key = f"fill_{cyl}_{temp:+.0f}C_{model}_s"
                out[key] = fill_time(model, str(CIRCUIT), circuit, cyl, temp, 2.0)
            near = min(table, key=lambda tc: abs(tc - temp))
            out[f"fill_{cyl}_{temp:+.0f}C_egs52_{egs52}_{near:+.0f}C_s"] = table[near] / 1e3
    return out


def stall_heat(temp_c: float = 20.0) -> Json:
    """Converter stall in 1st on the acausal reference: how fast the oil warms, and the
    sump's energy balance against the engine's work over the settled last second."""
    tr, plant = first_gear_stall("acausal", str(CIRCUIT), temp_c)
    work, heat = stall_balance(tr, plant, 2.0, 3.0)
    t, temp = tr["t"], tr["T/oil"]
    i = int(np.searchsorted(t, 2.0))
    return {
        "stall_oil_warming_k_per_s": float((temp[-1] - temp[i]) / (t[-1] - t[i])),
        "stall_energy_residual": (heat - work) / work,
    }


def bench_vehicle(wet_friction: float = 0.5) -> Json:
    out: Json = {}
    out.update(launch())
    wet = launch(wet_friction) if _has_input("road/friction") else {}
    out.update({f"wet_{k}": v for k, v in wet.items()})
    out.update(elasticity())
    out["top_speed_kmh"] = top_speed()
    if _has_speed_limit():
        out["top_speed_unlimited_kmh"] = top_speed(limited=False)
    out.update(line_offset())
    if _circuit().thermal is not None:
        out.update(fills())
        out.update(stall_heat())
    return out


def _has_input(name: str) -> bool:
    return name in plant_inputs(_circuit())


def _has_speed_limit() -> bool:
    road = road_of(_net())
    return road is not None and math.isfinite(road.speed_limit_kmh)


def print_table(res: Json) -> None:
    for k, v in res.items():
        real = REAL.get(k, "")
        shown = f"{v:.4g}" if isinstance(v, float) else str(v)
        print(f"{k:28s} {shown:>10s}   {real}")
