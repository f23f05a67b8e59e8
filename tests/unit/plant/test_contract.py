"""The Plant contract: models by name with their own options, one output type for both
formulations in the closed loop, and the fault switches a plant makes itself on its step."""

from __future__ import annotations

import re
from collections.abc import Mapping

import numpy as np
import pytest
from support import ROOT

from gbtest.errors import InputError
from gbtest.plant.base import Outputs, Plant
from gbtest.plant.models import MODELS, REGISTRY, make_plant, option_defaults, options_for
from gbtest.scenario.load import load_scenario

BAR = 1e5
PAPER = load_scenario(ROOT / "scenarios" / "paper_n12.toml")
STUCK = ("eds_stuck", "EDS5", 1.0 * BAR)  # EDS5 is at about 4.5 bar from t = 0


def closed(model: str) -> Plant:
    return make_plant(model, PAPER.network, PAPER.inputs, closed_loop=True)


@pytest.mark.parametrize(
    "model,option,owner", [("causal", "rtol", "acausal"), ("causal", "method", "acausal"),
                           ("acausal", "step", "causal")],
)  # fmt: skip
def test_an_option_of_the_other_model_is_refused_naming_it_and_its_model(
    model: str, option: str, owner: str
) -> None:
    with pytest.raises(InputError) as exc:
        make_plant(model, PAPER.network, PAPER.inputs, "s.toml", options={option: 1e-3})
    assert str(exc.value) == (
        f"s.toml: plant.{option}: an option of the {owner} model, not of the {model} model"
    )


def test_an_option_of_no_model_and_an_unknown_model_are_refused() -> None:
    with pytest.raises(InputError, match=r"^s\.toml: plant\.stepp: unknown option; the causal "
                       r"model takes step$"):  # fmt: skip
        make_plant("causal", PAPER.network, PAPER.inputs, "s.toml", options={"stepp": 1e-3})
    with pytest.raises(InputError, match=r"^s\.toml: model: expected one of causal, acausal$"):
        make_plant("modelica", PAPER.network, PAPER.inputs, "s.toml")


def test_each_model_takes_its_own_options_and_states_their_defaults() -> None:
    assert MODELS == ("causal", "acausal")
    assert option_defaults("causal") == {"step": 1e-3}
    assert option_defaults("acausal") == {"method": "BDF", "rtol": 1e-6, "atol": 1e-6}
    table = {"step": 5e-4, "method": "LSODA", "rtol": 1e-5}  # a scenario's [plant]
    assert options_for("causal", table) == {"step": 5e-4}
    assert options_for("acausal", table) == {"method": "LSODA", "rtol": 1e-5}
    plant = make_plant("causal", PAPER.network, PAPER.inputs, options={"step": 5e-4})
    assert plant.h == 5e-4 and type(plant) is REGISTRY["causal"]


@pytest.mark.parametrize("model", MODELS)
def test_a_plant_made_for_the_open_loop_does_not_advance(model: str) -> None:
    plant = make_plant(model, PAPER.network, PAPER.inputs)
    with pytest.raises(ValueError, match="make it with closed_loop=True"):
        plant.advance(0.01, {})


@pytest.mark.parametrize("model", MODELS)
def test_advance_gives_the_same_output_type_on_both_models(model: str) -> None:
    plant = closed(model)
    before = plant.outputs  # the initial speeds, before the first step
    assert isinstance(before, Outputs)
    assert set(before) == {f"w/{name}" for name in plant.net.index}
    for k in range(5):
        out = plant.advance((k + 1) * 0.01, {"i/EDS1": 0.85})
    assert isinstance(out, Outputs) and isinstance(out, Mapping)
    assert plant.outputs is out and plant.recorded_steps == 50
    assert {"p/line", "p/A", "x/E", "w/engine", "w/IN", "w/OUT", "w/wheels"} <= set(out)
    tr = plant.trace()
    for name in ("p/line", "p/E", "x/A", "w/engine", "w/IN"):
        assert out[name] == out.output(name) == plant.output(name) == tr[name][-1], name
    with pytest.raises(TypeError):
        out["p/line"] = 0.0  # type: ignore[index]


@pytest.mark.parametrize("model", MODELS)
def test_the_trace_from_a_row_on_is_the_tail_of_the_whole_trace(model: str) -> None:
    """What a live view reads as the run goes: the same rows as the trace at its end."""
    plant = closed(model)
    pieces, sent = [], 0
    for k in range(6):
        plant.advance((k + 1) * 0.01, {"i/EDS1": 0.85 - 0.05 * k})
        piece = plant.trace_from(sent)
        sent += len(piece["t"])
        pieces.append(piece)
    whole = plant.trace()
    assert sent == len(whole["t"]) == plant.recorded_steps
    for name, values in whole.items():
        joined = np.concatenate([p[name] for p in pieces])
        np.testing.assert_array_equal(joined, values, err_msg=name)


@pytest.mark.parametrize("model", MODELS)
def test_a_scheduled_switch_inside_an_advance_is_made_at_its_instant(model: str) -> None:
    """Scheduled for 0.205 s, inside the advance from 0.2 to 0.21 s, the switch acts as one
    made by hand between advances at 0.205 s."""
    by_hand, scheduled = closed(model), closed(model)
    scheduled.schedule_faults([(0.205, *STUCK)])
    for k in range(20):
        by_hand.advance((k + 1) * 0.01, {})
        scheduled.advance((k + 1) * 0.01, {})
    by_hand.advance(0.205, {})
    by_hand.set_fault(*STUCK)
    by_hand.advance(0.21, {})
    scheduled.advance(0.21, {})
    assert scheduled.faults == {STUCK[:2]: STUCK[2]}
    a, b = by_hand.trace(), scheduled.trace()
    assert np.array_equal(a["t"], b["t"])
    assert b["p/eds5"][-1] < 0.5 * b["p/eds5"][199]  # the fault acts within the advance
    for name in ("p/eds5", "p/line", "w/engine"):
        assert np.array_equal(a[name], b[name]), name


def test_the_causal_plant_switches_on_its_step_nearest_the_instant() -> None:
    def eds5(t: float) -> np.ndarray:
        plant = closed("causal")
        plant.schedule_faults([(t, *STUCK)])
        for k in range(21):
            plant.advance((k + 1) * 0.01, {})
        return plant.trace()["p/eds5"]

    on_step = eds5(0.203)
    assert not np.array_equal(eds5(0.204), on_step)
    for t in (0.2026, 0.2034):
        assert np.array_equal(eds5(t), on_step), t


def test_a_schedule_out_of_order_is_refused() -> None:
    plant = closed("causal")
    with pytest.raises(ValueError, match="must be sorted by time"):
        plant.schedule_faults([(0.3, *STUCK), (0.2, "eds_stuck", "EDS5", float("nan"))])


def test_no_module_outside_the_plant_package_names_a_formulation_class() -> None:
    names = re.compile(r"\b(AcausalPlant|CausalPlant)\b")
    plant_pkg, plant_tests = ROOT / "gbtest" / "plant", ROOT / "tests" / "unit" / "plant"
    offenders = [
        str(p.relative_to(ROOT))
        for folder in (ROOT / "gbtest", ROOT / "tests", ROOT / "benchmarks")
        for p in folder.rglob("*.py")
        if plant_pkg not in p.parents and plant_tests not in p.parents
        and names.search(p.read_text())
    ]  # fmt: skip
    assert offenders == []
