"""How each catalogue fault acts, at the place its class names: on the plant (a plant fault
switched on and off: ``PLANT_EFFECTS``, ``Injection.plant_schedule``), at the I/O unit
(actuator currents, the output-stage diagnosis and the sensor readings:
``gbtest.run.io_unit``), or on the bus (``gbtest.can.faultbus``). Random faults draw from
generators seeded by the run's seed and the fault's position, so a run is reproducible."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gbtest.faults.catalogue import FaultInstance, FaultSpec
from gbtest.plant.faults import PLANT_FAULTS

# catalogue fault -> (plant fault kind, its value from the fault's parameters)
PLANT_EFFECTS: dict[str, tuple[str, Callable[[dict[str, float]], float]]] = {
    "hydraulic.eds_stuck": ("eds_stuck", lambda p: 1e5 * p["pressure_bar"]),
    "hydraulic.slow_response": ("eds_lag", lambda p: p["factor"]),
    "hydraulic.characteristic_shift": ("eds_offset", lambda p: 1e-3 * p["offset_ma"]),
    "hydraulic.spool_stuck": ("mv_stuck", lambda p: p["position"]),
    "hydraulic.seal_leakage": ("leak", lambda p: p["coefficient"]),
    "hydraulic.pump_wear": ("pump_delivery", lambda p: p["efficiency"]),
    "hydraulic.low_oil_level": ("pump_delivery", lambda p: 1.0 - p["aeration"]),
    "mechanical.friction_loss": ("mu_factor", lambda p: p["factor"]),
    "mechanical.freewheel_failure": ("freewheel_failed", lambda p: 1.0),
}
IO_EFFECTS = ("open_circuit", "short_to_ground", "short_to_battery")
SENSOR_EFFECTS = ("offset", "gain", "drift", "freeze", "dropout", "noise")
BUS_EFFECTS = ("frame_loss", "timeout", "frozen_counter", "wrong_crc", "wrong_length", "delay")


def has_effect(spec: FaultSpec) -> bool:
    """Whether gbtest knows how to inject the catalogue's fault where its class acts."""
    if spec.acts == "plant":
        return spec.key in PLANT_EFFECTS
    return spec.name in {"io": IO_EFFECTS, "sensor": SENSOR_EFFECTS, "bus": BUS_EFFECTS}[spec.acts]


def rng_for(seed: int, fault: FaultInstance) -> np.random.Generator:
    return np.random.default_rng([seed, fault.index])


@dataclass
class Injection:
    """The faults of one run, ready to act."""

    faults: list[FaultInstance]
    seed: int = 0

    def __post_init__(self) -> None:
        self._rng = {f.index: rng_for(self.seed, f) for f in self.faults}
        # by where they act, once: the loop asks every 10 ms
        self._of = {acts: [f for f in self.faults if f.spec.acts == acts]
                    for acts in ("io", "plant", "sensor", "bus")}  # fmt: skip

    def of(self, acts: str) -> list[FaultInstance]:
        return self._of[acts]

    # -- plant ------------------------------------------------------------------------------
    def plant_schedule(self) -> list[tuple[float, str, str, float]]:
        """(t, plant fault kind, target, value), sorted: on at start, back to neutral at end."""
        # (t, 0 for an end / 1 for a start, ...): at one instant a fault's end comes before
        # the next one's start on the same target
        steps: list[tuple[float, int, str, str, float]] = []
        for f in self.of("plant"):
            kind, value = PLANT_EFFECTS[f.spec.key]
            steps.append((f.start, 1, kind, f.target, float(value(f.params))))
            if math.isfinite(f.end):
                steps.append((f.end, 0, kind, f.target, PLANT_FAULTS[kind].neutral))
        steps.sort(key=lambda s: (s[0], s[1]))
        return [(t, kind, target, v) for t, _, kind, target, v in steps]

    def rng(self, fault: FaultInstance) -> np.random.Generator:
        return self._rng[fault.index]
