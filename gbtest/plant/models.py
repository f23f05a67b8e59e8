"""The plant models by name: one registry, ``make_plant``."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gbtest.errors import InputError
from gbtest.plant.acausal import AcausalPlant
from gbtest.plant.base import Plant
from gbtest.plant.causal import CausalPlant
from gbtest.signals import Signal

MODELS = ("causal", "acausal")


def make_plant(
    model: str,
    circuit: str | Path,
    inputs: Mapping[str, Signal],
    source: str = "<inputs>",
    **opts: Any,
) -> Plant:
    """A plant of the named model; options that belong to the other model are ignored."""
    if model == "acausal":
        keep = {k: v for k, v in opts.items() if k in ("method", "rtol", "atol", "vehicle")}
        return AcausalPlant(circuit, inputs, source=source, **keep)
    if model == "causal":
        keep = {k: v for k, v in opts.items() if k in ("step", "vehicle")}
        return CausalPlant(circuit, inputs, source=source, **keep)
    raise InputError(source, "model", f"expected one of {', '.join(MODELS)}")
