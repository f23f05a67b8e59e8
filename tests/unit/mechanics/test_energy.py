"""Energy balance: work of the sources = change of kinetic and spring energy + dissipation.

The work of every load and the power dissipated by every sliding element are integrated as
states alongside the motion, so the balance is an independent check of the friction torques,
the constraint solution and the event handling (no energy may appear at a stick/slip event).
"""

from __future__ import annotations

import numpy as np
from support import REFERENCE

from gbtest.mechanics.engine import Engine
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.loads import SpringDamper
from gbtest.mechanics.simulate import simulate
from gbtest.signals import Constant, Ramp, Step


def test_coupled_clutches_energy_balance_closes_to_1e_4() -> None:
    net = load_network(REFERENCE / "networks" / "msl" / "coupled_clutches.toml")
    res = simulate(net, 1.5)
    w_source = res.work_loads[:, 0]
    dissipated = -res.work_friction.sum(axis=1)
    d_kinetic = res.kinetic_energy() - res.kinetic_energy()[0]
    residual = w_source - (d_kinetic + dissipated)
    scale = np.max(np.abs(w_source)) + np.max(dissipated) + res.kinetic_energy()[0]
    assert dissipated[-1] > 30.0  # the clutches do dissipate: this is no trivial balance
    assert np.max(np.abs(residual)) / scale < 1e-4


def test_powertrain_energy_balance_with_spring_converter_and_shift() -> None:
    inputs = {
        "pedal": Step(1.0, start_time=0.5),
        "f/A": Constant(1.0),
        "f/E": Ramp(1.0, 0.4, start_time=3.0),
    }
    net = load_network(REFERENCE / "powertrain" / "e39_540i.toml", inputs=inputs)
    res = simulate(net, 4.0, dt_out=0.005)
    sd = next(i for i, ld in enumerate(net.loads) if isinstance(ld, SpringDamper))
    # The spring-damper's work is minus (spring energy gained + damper dissipation); the
    # engine's work goes into motion, the road, the tyres' and clutches' slip and the meshes.
    total_work = res.work_loads.sum(axis=1) + res.work_friction.sum(axis=1) - res.work_mesh
    d_kinetic = res.kinetic_energy() - res.kinetic_energy()[0]
    residual = total_work - d_kinetic
    scale = np.max(np.abs(res.work_loads)) + np.max(np.abs(res.work_friction))
    assert np.max(np.abs(residual)) / scale < 1e-4
    # the meshes take a few per cent of the engine's work in 1st and through the 1-2 shift
    engine = next(i for i, ld in enumerate(net.loads) if isinstance(ld, Engine))
    engine_work = res.work_loads[-1, engine]
    assert 0.01 < res.work_mesh[-1] / engine_work < 0.08
    spring = res.potential_energy()
    assert spring.max() > 1.0  # the driveline winds up under the launch torque
    assert -res.work_loads[-1, sd] > spring[-1] - spring[0]  # and its damper dissipates
