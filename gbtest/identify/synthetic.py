"""Synthetic recordings with a known truth, to show what identification finds: a scenario's
plant run with some parameters changed, only the signals a car has kept, with sensor noise
and the CAN signals' quantisation (``[synthetic]`` of reference/identify.toml)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from gbtest.identify.settings import settings
from gbtest.parameters import parse
from gbtest.plant.models import make_plant
from gbtest.scenario.model import Scenario
from gbtest.trace import Trace

COMMANDS = ("i/", "mv/", "in/")  # the actuator commands and driver inputs, as given


def synthetic_recording(
    sc: Scenario, truth: Mapping[str, float], seed: int = 0, model: str = "causal"
) -> Trace:
    """The scenario's plant with ``truth`` set (parameter paths), as a recording of a car."""
    changed = sc.parameters + parse(dict(truth), "truth")
    plant = make_plant(
        model, sc.network, sc.inputs, sc.file, parameters=changed, oil_temp_c=sc.oil_temp_c
    )
    tr = plant.run(sc.duration)
    rng = np.random.default_rng(seed)
    out: Trace = {k: v for k, v in tr.items() if k == "t" or k.startswith(COMMANDS)}
    for name, (noise, bit) in car_signals().items():
        out[name] = np.round((tr[name] + rng.normal(0.0, noise, len(tr[name]))) / bit) * bit
    return out


def car_signals() -> dict[str, tuple[float, float]]:
    """What a car measures: (sensor noise 1 σ, resolution on the bus) by signal, SI
    (``[synthetic.signals]`` of reference/identify.toml)."""
    table = _synthetic()["signals"]
    return {k: (float(v["noise"]), float(v["bit"])) for k, v in table.items()}


def truth_factors() -> dict[str, float]:
    """The parameters a synthetic recording changes, by path: factor on the nominal value."""
    return {k: float(v) for k, v in _synthetic()["truth"].items()}


def _synthetic() -> dict[str, Any]:
    table = settings()["synthetic"]
    assert isinstance(table, dict)
    return table
