"""Runs that share a process's memo (``gbtest.memo``) compute what fresh processes without it
compute, to the last bit: what a run changes (its faults, the oil's temperature, the inputs
bound to the network) does not reach the next run through a kept value."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

from support import ROOT

from gbtest import memo
from gbtest.run.runner import run_scenario
from gbtest.scenario.load import parse_scenario
from gbtest.schema import Doc, read_toml
from gbtest.session.variant import trace_digest

# one run of a scenario document in this process, printing its trace's digest
_FRESH = """
import json, sys
from gbtest.run.runner import run_scenario
from gbtest.scenario.load import parse_scenario
from gbtest.session.variant import trace_digest
doc, file = json.loads(sys.stdin.read())
print(trace_digest(run_scenario(parse_scenario(doc, file)).trace))
"""


def _variants() -> list[tuple[Doc, str]]:
    """Variants that differ in what a run changes: faults switched into the network and the
    circuit, the oil's temperature, the vehicle's mass (another network's mode systems);
    open and closed loop, and the drivetrain alone."""
    file = str(ROOT / "scenarios" / "paper_n12.toml")
    base = read_toml(Path(file), None)
    faulted = copy.deepcopy(base)
    faulted["initial"] = {"oil_temp_c": -10.0}
    faulted["fault"] = [
        {"fault": "mechanical.friction_loss", "target": "E", "factor": 0.3, "start": 2.0},
        {"fault": "hydraulic.seal_leakage", "target": "A", "coefficient": 5e-10, "start": 1.2},
        {"fault": "mechanical.freewheel_failure", "target": "FF", "start": 2.5},
    ]
    faulted["expect"] = {}
    heavy = copy.deepcopy(base)
    heavy["vehicle"] = {"mass": 2300.0}
    closed_file = str(ROOT / "scenarios" / "paper_n12_closed_loop.toml")
    closed = read_toml(Path(closed_file), None)
    closed["scenario"]["duration"] = 3.0
    closed["fault"] = [{"fault": "hydraulic.pump_wear", "target": "pump", "start": 1.5}]
    closed["expect"] = {}
    stall_file = str(ROOT / "scenarios" / "stall_test.toml")
    stall = read_toml(Path(stall_file), None)
    return [(faulted, file), (base, file), (heavy, file), (closed, closed_file),
            (stall, stall_file), (base, file)]  # fmt: skip


def test_runs_in_one_process_equal_fresh_runs_without_the_memo() -> None:
    variants = _variants()
    memo.clear()
    shared: list[str] = []
    ops: dict[object, str] = {}  # the mode operators as first kept: shared, never written
    for doc, file in variants:
        shared.append(trace_digest(run_scenario(parse_scenario(doc, file)).trace))
        ops = _mode_ops() | ops
    assert {k: v for k, v in _mode_ops().items() if k in ops} == ops
    assert memo.kinds()["mode_systems"].stats.hits >= 3  # it did keep them
    env = {**os.environ, "PYTHONPATH": str(ROOT), memo.OFF: "off"}
    for (doc, file), digest in zip(variants[:-1], shared, strict=False):
        out = subprocess.run(
            [sys.executable, "-c", _FRESH], input=json.dumps([doc, file]), env=env,
            capture_output=True, text=True, check=False, cwd=ROOT,
        )  # fmt: skip
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip() == digest, doc["scenario"]["name"]
    # the nominal run after all the others, as the first time
    assert shared[-1] == shared[1]


def _mode_ops() -> dict[object, str]:
    """The digest of each kept set of mode operators, by its key."""
    kept = memo.kinds()["mode_systems"]._entries.items()
    return {key: memo.array_digest(*ops.views) for key, (_, ops) in kept}
