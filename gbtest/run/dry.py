"""The signals a scenario's trace will have, found before it runs: the scenario run for one
controller cycles (its expectations, faults and rolling start left out), on the model and
controller it names. What the trace holds depends on the network, the circuit, the inputs
and the controller; the real code that builds it says it, so no second list of names can
drift from it.

``check`` and ``run`` use it to refuse a limit on an unknown signal before the simulation,
not after it."""

from __future__ import annotations

import dataclasses

from gbtest.run.runner import run_scenario
from gbtest.scenario.model import Expectations, Scenario
from gbtest.scoring.expectations import check_signals

DRY_S = 0.02  # s: two controller cycles, twenty plant steps
_signals: dict[tuple[object, ...], frozenset[str]] = {}  # by what decides the trace's names


def trace_signals(sc: Scenario, model: str | None = None) -> frozenset[str]:
    """The names of the signals in the scenario's trace, on its model or on ``model`` (a
    plant model the command line chooses: the two plant models' traces differ a little)."""
    model = model if model is not None and sc.model != "drivetrain" else sc.model
    key = (str(sc.network), model, sc.controller, tuple(sorted(sc.inputs)))
    if key not in _signals:
        # faults and a rolling start change values, not names: left out, as is their cost
        short = dataclasses.replace(sc, model=model, duration=DRY_S, expect=Expectations(),
                                    xfail=None, faults=[], initial=None)  # fmt: skip
        _signals[key] = frozenset(run_scenario(short).trace)
    return _signals[key]


def check_limit_signals(sc: Scenario, model: str | None = None) -> None:
    """The signals the scenario's limits name are its trace's (InputError, one line each);
    a scenario against hardware is checked when it has run (no bus to try it on here)."""
    if sc.expect.limits and sc.controller != "hardware":
        check_signals(sc, trace_signals(sc, model))
