"""The rest bus's engine controller, compiled: bit for bit the engine's Python model (the
driver's torque, and the torque under the gearbox controller's limit and the road
limiters' cap) over random speeds, pedals and limits, stalled, limited and free."""

from __future__ import annotations

import struct

import numpy as np
from support import REFERENCE

from gbtest.hydraulics.circuit import load_circuit
from gbtest.mechanics.engine import NO_LIMIT, Engine
from gbtest.mechanics.loader import load_network
from gbtest.run.engine_ecu import EngineEcu

NET = load_network(load_circuit(REFERENCE / "hydraulics" / "zf5hp24.toml").mechanics)


def test_the_compiled_torques_are_the_python_models_to_the_bit() -> None:
    engine = next(ld for ld in NET.loads if isinstance(ld, Engine))
    assert engine.road is not None  # the reference car has the road limiters to test
    ecu = EngineEcu(engine)
    rng = np.random.default_rng(7)
    limited = free = 0
    for _ in range(3000):
        top = 1.2 * engine.w_cut if np.isfinite(engine.w_cut) else 800.0
        w = float(rng.choice([0.0, -0.0, engine.w_stall, engine.w_idle, rng.uniform(-10.0, top)]))
        pedal = float(rng.choice([0.0, 1.0, rng.uniform(0.0, 1.0)]))
        limit = float(rng.choice([NO_LIMIT, rng.uniform(-100.0, 500.0)]))
        w_body = float(rng.uniform(0.0, 120.0))
        # the driven wheels at the body's speed, or slipping into traction control
        w_wheels = w_body + float(rng.choice([0.0, rng.uniform(0.0, 3.0)]))
        cap = engine.cap_at(w_body, w_wheels)[0]
        driver = engine.driver_torque(w, pedal)
        actual = engine.torque_at(w, pedal, limit, cap)[0]
        got = ecu.torques(w, pedal, limit, w_body, w_wheels)
        # bit patterns: == would take -0.0 for 0.0
        assert struct.pack("<2d", *got) == struct.pack("<2d", driver, actual), (w, pedal, limit)
        limited += actual != driver
        free += actual == driver
    assert limited > 300 and free > 300  # both branches taken
