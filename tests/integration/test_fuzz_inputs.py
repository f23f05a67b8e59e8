"""A property-based fuzzer of the data files (hypothesis): valid scenario, sweep, calibration
and network documents, mutated (wrong types, non-finite numbers, out-of-range values,
missing and unknown keys, wrong nesting), must each either run or be refused by
`gbtest check` with exit 2, every line of it one `gbtest: error:` naming the file; never a
traceback, never an internal error, never refused by `run` after `check` passed.

The normal suite runs a fixed, bounded set of examples (GBTEST_FUZZ_EXAMPLES, default 12 per
document); the nightly workflow runs many more, with fresh random seeds
(GBTEST_FUZZ_EXAMPLES=300 GBTEST_FUZZ_RANDOM=1)."""

from __future__ import annotations

import copy
import math
import os
from pathlib import Path
from typing import Any

import pytest
from documents import SCENARIOS, dumps, load
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support import ROOT
from typer.testing import CliRunner

from gbtest.cli import app

EXAMPLES = int(os.environ.get("GBTEST_FUZZ_EXAMPLES", "12"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=not os.environ.get("GBTEST_FUZZ_RANDOM"),
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
MAX_LINE = 400  # a message clips what it quotes of the input

NASTY: list[object] = [
    math.nan, math.inf, -math.inf, 0, -1, -1e300, 1e300, 1e-300, 0.5, 2, 3.0, "", "x", "D",
    "p/A", True, [], [1, "a"], [math.nan], {}, {"x": 1}, [[0.0, "N"]], "a" * 600,
]  # fmt: skip


def _paths(node: object, prefix: tuple[object, ...] = ()) -> list[tuple[object, ...]]:
    """Every key path in the document, lists' items included."""
    out: list[tuple[object, ...]] = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append((*prefix, k))
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((*prefix, i))
            out += _paths(v, (*prefix, i))
    return out


def _mutate(doc: dict[str, Any], data: st.DataObject) -> dict[str, Any]:
    doc = copy.deepcopy(doc)
    for _ in range(data.draw(st.integers(1, 3), label="mutations")):
        paths = _paths(doc)
        if not paths:
            break
        path = data.draw(st.sampled_from(paths), label="path")
        parent: Any = doc
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        kind = data.draw(st.sampled_from(["replace", "delete", "unknown", "wrap", "scale"]))
        if kind == "replace":
            parent[key] = copy.deepcopy(data.draw(st.sampled_from(NASTY), label="value"))
        elif kind == "delete":
            del parent[key]
        elif kind == "unknown" and isinstance(parent[key], dict):
            parent[key]["no_such_field"] = 1.0
        elif kind == "wrap":
            parent[key] = [parent[key]]
        elif kind == "scale" and isinstance(parent[key], int | float):
            parent[key] = parent[key] * data.draw(st.sampled_from([-1.0, 0.0, 1e6, 1e-6]))
    return doc


def _lines_ok(stderr: str, only_errors: bool) -> None:
    """No traceback, no internal error, each error one clipped line (``only_errors``:
    nothing else on stderr, as from check; run shows its progress there too)."""
    assert "Traceback" not in stderr, stderr
    assert "internal error" not in stderr, stderr
    for line in stderr.splitlines():
        if line.startswith("gbtest: error:"):
            assert len(line) <= MAX_LINE, f"{len(line)} characters: {line[:200]}..."
        else:
            assert not only_errors, stderr


def _check_then_run(file: Path, out: Path) -> None:
    runner = CliRunner()
    checked = runner.invoke(app, ["check", str(file)])
    assert checked.exception is None or isinstance(checked.exception, SystemExit), (
        f"check raised {checked.exception!r}"
    )
    assert checked.exit_code in (0, 2), checked.stdout + checked.stderr
    _lines_ok(checked.stderr, only_errors=True)
    if checked.exit_code == 2:
        assert file.name in checked.stderr, checked.stderr
        return
    ran = runner.invoke(app, ["run", str(file), "--out", str(out)])
    assert ran.exception is None or isinstance(ran.exception, SystemExit), (
        f"run raised {ran.exception!r}"
    )
    _lines_ok(ran.stderr, only_errors=False)
    # check is the promise that a file will run: a pass or a failed expectation, no refusal
    assert ran.exit_code in (0, 1), f"check passed, run exited {ran.exit_code}: {ran.stderr}"


def _fuzz_runs(base: dict[str, Any], file: Path, out: Path) -> None:
    """The unmutated document passes; each mutation of it runs or is refused in one line."""
    file.write_text(dumps(base))
    res = CliRunner().invoke(app, ["run", str(file), "--out", str(out)])
    assert res.exit_code == 0, f"the unmutated document must pass: {res.stdout}{res.stderr}"

    @FUZZ
    @given(data=st.data())
    def one(data: st.DataObject) -> None:
        try:
            file.write_text(dumps(_mutate(base, data)))
        except TypeError:
            return  # not representable in TOML (a key path the writer cannot say)
        _check_then_run(file, out)

    one()


@pytest.mark.parametrize("seed", sorted(SCENARIOS))
def test_a_mutated_scenario_runs_or_is_refused_in_one_line(tmp_path: Path, seed: str) -> None:
    _fuzz_runs(SCENARIOS[seed](), tmp_path / f"{seed}.toml", tmp_path / "r")


def _sweep(tmp_path: Path) -> dict[str, Any]:
    """A sweep of two variants of the open-loop document (written beside it), with a fault
    axis and a heat map."""
    (tmp_path / "base.toml").write_text(dumps(SCENARIOS["open_loop"]()))
    return {
        "matrix": {
            "name": "fz",
            "scenarios": ["base.toml"],
            "parameters": {"vehicle.mass": [1700.0, 1900.0]},
            "fault": [
                {"fault": "none"},
                {"fault": "hydraulic.pump_wear", "target": "pump", "efficiency": 0.8,
                 "start": 1.0},
            ],
            "heatmap": [{"value": "verdict", "rows": "vehicle.mass"}],
        }
    }  # fmt: skip


def test_a_mutated_sweep_runs_or_is_refused_in_one_line(tmp_path: Path) -> None:
    _fuzz_runs(_sweep(tmp_path), tmp_path / "sweep.toml", tmp_path / "r")


@pytest.mark.parametrize("network", ["gearbox/zf5hp24.toml", "powertrain/e39_540i.toml"])
def test_a_mutated_network_is_shown_or_refused_in_one_line(tmp_path: Path, network: str) -> None:
    """`gbtest gearbox FILE`: the shift table and ratios of a network, or its errors."""
    base = load(f"reference/{network}")
    for inc in base.get("include", []):  # the copy names the reference's included files
        inc["file"] = str(ROOT / "reference" / Path(network).parent / inc["file"])
    file = tmp_path / "net.toml"

    @FUZZ
    @given(data=st.data())
    def one(data: st.DataObject) -> None:
        doc = _mutate(base, data)
        try:
            file.write_text(dumps(doc))
        except TypeError:
            return
        res = CliRunner().invoke(app, ["gearbox", str(file)])
        assert res.exception is None or isinstance(res.exception, SystemExit), (
            f"gearbox raised {res.exception!r}"
        )
        assert res.exit_code in (0, 2), res.stdout + res.stderr
        _lines_ok(res.stderr, only_errors=True)

    one()
