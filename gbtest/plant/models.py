"""The plant models by name: one registry, ``make_plant``; each model's options."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from gbtest.errors import InputError
from gbtest.parameters import Parameters
from gbtest.plant.acausal import AcausalPlant
from gbtest.plant.base import OIL_TEMP_C, Plant
from gbtest.plant.causal import CausalPlant
from gbtest.signals import Signal

REGISTRY: dict[str, type[Plant]] = {"causal": CausalPlant, "acausal": AcausalPlant}
MODELS = tuple(REGISTRY)


def model_class(model: str, source: str = "<inputs>") -> type[Plant]:
    """The class of the named model; InputError (one line) for an unknown name."""
    cls = REGISTRY.get(model)
    if cls is None:
        raise InputError(source, "model", f"expected one of {', '.join(MODELS)}")
    return cls


def option_defaults(model: str) -> dict[str, float | str]:
    """The options the named model takes, with their defaults."""
    return dict(model_class(model).OPTIONS)


def options_for(model: str, options: Mapping[str, float | str]) -> dict[str, float | str]:
    """Those of a model-neutral table of options (a scenario's ``[plant]``, which may hold
    the options of every model) that the named model takes."""
    takes = model_class(model).OPTIONS
    return {k: v for k, v in options.items() if k in takes}


def make_plant(
    model: str,
    circuit: str | Path,
    inputs: Mapping[str, Signal],
    source: str = "<inputs>",
    *,
    closed_loop: bool = False,
    parameters: Parameters | None = None,
    options: Mapping[str, float | str] | None = None,
    oil_temp_c: float = OIL_TEMP_C,
) -> Plant:
    """A plant of the named model on this circuit, driven by these input signals.

    ``closed_loop``: made to ``advance`` with input values set from outside as the run goes
    on (the acausal reference then holds every input), instead of to ``run`` on the
    signals. ``parameters``: fields of the circuit and network files a scenario sets.
    ``oil_temp_c``: the oil's temperature at the start, °C. ``options``: the model's own
    (``option_defaults(model)``); an option of another model, or of none, is refused with an
    InputError (one line) that names it and the model it belongs to."""
    cls = model_class(model, source)
    opts = dict(options or {})
    for name in opts:
        if name in cls.OPTIONS:
            continue
        owners = [m for m, c in REGISTRY.items() if name in c.OPTIONS]
        if owners:
            why = f"an option of the {' and '.join(owners)} model, not of the {model} model"
        else:
            why = f"unknown option; the {model} model takes {', '.join(cls.OPTIONS)}"
        raise InputError(source, f"plant.{name}", why)
    return cls(circuit, inputs, source, closed_loop, parameters, oil_temp_c, **opts)
