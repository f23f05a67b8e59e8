"""The oil's temperature on the plant (``gbtest bench vehicle``, tests/unit/hydraulics/
test_thermal.py): fill times over the temperature beside the EGS52 high-fill tables of the
notes (docs/hydraulics.md §1.4, §1.13), and the sump's energy balance at converter stall.

Fills, open loop on either formulation: the car at rest in N, the engine idling,
the hydraulics settled at the oil's temperature; at T_CMD the lever goes to D with the shift
solenoids that route the cylinder, and its channel is commanded to a high-fill pressure of
the cylinder's spring pressure at full stroke plus HIGH_FILL_PA (the EGS52's rule). The fill
time is from the command until the piston reaches the pack.
"""

from __future__ import annotations

import math

import numpy as np

from gbtest.hydraulics.actuation import SELECTOR_CODE
from gbtest.hydraulics.circuit import Circuit, Eds, load_circuit
from gbtest.mechanics.engine import Engine
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.initial import InitialState
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.network import Network
from gbtest.plant.base import Plant
from gbtest.plant.models import make_plant
from gbtest.signals import Constant, Ramp, Signal, Step, Table
from gbtest.trace import Trace

T_CMD = 0.1  # s, when the fill is commanded
HIGH_FILL_PA = 1.5e5  # Pa over the spring's full-stroke pressure (EGS52: spring + 1500 mbar)

# EGS52 high-fill times (ms) by ATF temperature (°C), from the notes' table (the Mercedes
# 722.6's K1 and B2, the nearest of its elements to the 5HP24's A and E by their duty: the
# clutch of every forward gear, and the brake of 2nd)
EGS52_HIGH_FILL_MS = {
    "K1": {-20.0: 600.0, 5.0: 360.0, 25.0: 220.0, 60.0: 160.0},
    "B2": {-20.0: 820.0, 5.0: 680.0, 25.0: 260.0, 60.0: 120.0},
}


def _current_for(eds: Eds, p_pilot: float) -> float:
    """The EDS current (A) whose set point is p_pilot (Pa), inside its band."""
    i_low, i_high = eds.current_band
    frac = min(max(p_pilot / eds.p_max, 0.0), 1.0)
    return i_low + (frac if eds.rising else 1.0 - frac) * (i_high - i_low)


def fill_inputs(circuit: Circuit, cylinder: str) -> dict[str, Signal]:
    """The plant inputs of the experiment for one routed cylinder."""
    cyl = circuit.cylinder(cylinder)
    key = next(bits for bits, tab in circuit.routing.by_mvs.items() if cylinder in tab)
    channel = circuit.routing.by_mvs[key][cylinder]
    valve = next(v for v in circuit.valves if v.out == channel)
    eds = next(e for e in circuit.eds if e.out == valve.pilot)
    p_spring = (cyl.spring_preload + cyl.spring_rate * cyl.stroke) / cyl.area
    p_pilot = (p_spring + HIGH_FILL_PA - valve.offset) / valve.gain
    n, d = SELECTOR_CODE["N"], SELECTOR_CODE["D"]
    inputs: dict[str, Signal] = {
        "selector": Table([0.0, T_CMD, T_CMD], [n, n, d]),
        f"i/{eds.name}": Step(_current_for(eds, p_pilot) - 1.0, 1.0, T_CMD),
        "brake": Step(0.0, 1.0),
    }
    for name, bit in zip(circuit.routing.mvs, key, strict=True):
        inputs[f"mv/{name}"] = Step(float(bit), 0.0, T_CMD)
    # the other EDS at their released end: no other element fills meanwhile
    for e in circuit.eds:
        inputs.setdefault(f"i/{e.name}", Step(0.0, 0.0 if e.rising else 1.0))
    return inputs


def fill_time(
    model: str, circuit_file: str, circuit: Circuit, cylinder: str, temp_c: float, t_max: float
) -> float:
    """s from the command until the piston reaches the pack; NaN if not within t_max."""
    inputs = fill_inputs(circuit, cylinder)
    plant = make_plant(model, circuit_file, inputs, "fill", oil_temp_c=temp_c)
    plant.start(InitialState(0.0, "N"))
    plant.settle()
    tr = plant.run(T_CMD + t_max)
    stroke = circuit.cylinder(cylinder).stroke
    t, x = tr["t"], tr[f"x/{cylinder}"]
    after = t >= T_CMD
    hit = np.nonzero(after & (x >= stroke))[0]
    return float(t[hit[0]] - T_CMD) if len(hit) else math.nan


def gear_mvs(circuit: Circuit, net: Network, gear: str) -> tuple[int, ...]:
    """The first shift-solenoid pattern of D whose routing applies every element of the gear
    that has a cylinder."""
    elements = {net.element(name).name for name in gearbox_of(net).engaged(gear)}
    cylinders = {c.name for c in circuit.cylinders if c.element in elements}
    return next(bits for bits, tab in circuit.routing.by_mvs.items() if cylinders <= set(tab))


def stall_inputs(circuit: Circuit, first_gear_mvs: tuple[int, ...]) -> dict[str, Signal]:
    """Converter stall: lever in D with the solenoids of 1st, both brakes full, the pedal
    to the floor from 0.5 s to 0.8 s; every EDS at its default current."""
    inputs: dict[str, Signal] = {
        "selector": Constant(SELECTOR_CODE["D"]),
        "pedal": Ramp(height=1.0, duration=0.3, start_time=0.5),
        "brake": Constant(1.0),
    }
    for name, bit in zip(circuit.routing.mvs, first_gear_mvs, strict=True):
        inputs[f"mv/{name}"] = Constant(float(bit))
    return inputs


def stall(
    model: str, circuit_file: str, inputs: dict[str, Signal], temp_c: float, t_end: float = 3.0
) -> tuple[Trace, Plant]:
    plant = make_plant(model, circuit_file, inputs, "stall", oil_temp_c=temp_c)
    return plant.run(t_end), plant


def first_gear_stall(
    model: str, circuit_file: str, temp_c: float, t_end: float = 3.0
) -> tuple[Trace, Plant]:
    """A converter stall in 1st on the circuit's gearbox (stall_inputs, gear_mvs)."""
    circuit = load_circuit(circuit_file)
    inputs = stall_inputs(circuit, gear_mvs(circuit, load_network(circuit.mechanics), "1"))
    return stall(model, circuit_file, inputs, temp_c, t_end)


def stall_balance(tr: Trace, plant: Plant, t0: float, t1: float) -> tuple[float, float]:
    """(engine work less the kinetic energy the shafts gained, heat the sump took) over
    [t0, t1] of a stall, J: the engine's from its map at full pedal (not the thermal code),
    the sump's from C·ΔT and what its cooler carried off. At stall nothing else dissipates:
    the converter and the pump put all of the engine's power into the oil."""
    engine = next(ld for ld in plant.net.loads if isinstance(ld, Engine))
    th = plant.circuit.thermal  # as the plant runs it: the coolant of a cold start
    if th is None:
        raise ValueError(f"{plant.circuit.file}: the circuit has no [thermal] table")
    t = tr["t"]
    sel = (t >= t0) & (t <= t1)
    ts, temp = t[sel], tr["T/oil"][sel]
    w_e = tr[f"w/{plant.net.shafts[engine.shaft].name}"][sel]
    p_eng = np.array([engine.torque_at(float(w), 1.0, math.inf)[0] * w for w in w_e])
    inertia = plant.net.J()
    ke = [
        0.5
        * sum(inertia[i] * tr[f"w/{s.name}"][sel][k] ** 2 for i, s in enumerate(plant.net.shafts))
        for k in (0, -1)
    ]
    work = float(np.trapezoid(p_eng, ts)) - float(ke[1] - ke[0])
    cooled = float(np.trapezoid(th.cooler_conductance * (temp - th.coolant_c), ts))
    return work, th.heat_capacity * float(temp[-1] - temp[0]) + cooled
