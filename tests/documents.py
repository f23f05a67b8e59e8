"""Documents for the bad-input tests: a TOML writer (the standard library reads TOML only),
enough for gbtest's data files as the tests mutate them, non-finite numbers and odd nestings
included; and valid scenario documents to mutate, short, that pass as they are."""

from __future__ import annotations

import copy
import json
import math
import tomllib
from collections.abc import Mapping
from typing import Any

from support import ROOT


def _key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "-_" for c in k) else json.dumps(k)


def _value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a TOML basic string
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"no TOML for {type(v).__name__}")


def dumps(doc: Mapping[str, object], prefix: str = "") -> str:
    """Scalars and inline values first, then tables, then arrays of tables."""
    lines = []
    tables, arrays = [], []
    for k, v in doc.items():
        if isinstance(v, Mapping):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v):
            arrays.append((k, v))
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    out = "\n".join(lines) + ("\n" if lines else "")
    for k, v in tables:
        name = f"{prefix}{_key(k)}"
        out += f"\n[{name}]\n" + dumps(v, name + ".")
    for k, v in arrays:
        name = f"{prefix}{_key(k)}"
        for item in v:
            out += f"\n[[{name}]]\n" + dumps(item, name + ".")
    return out


def short(doc: dict[str, Any], seconds: float, gears: list[str]) -> dict[str, Any]:
    """The scenario cut to ``seconds``: the expectations past its end left out."""
    doc = copy.deepcopy(doc)
    doc["scenario"]["duration"] = seconds
    expect = doc.setdefault("expect", {})
    expect["gear_sequence"] = gears
    jerk = expect.get("max_jerk")
    if isinstance(jerk, dict) and jerk.get("before", 0.0) > seconds:
        del expect["max_jerk"]
    for kind in ("event", "limit"):
        kept = [e for e in expect.get(kind, []) if e.get("before", 0.0) <= seconds
                and e.get("after", 0.0) < seconds]  # fmt: skip
        expect.pop(kind, None)
        if kept:
            expect[kind] = kept
    return doc


def load(rel: str) -> dict[str, Any]:
    with open(ROOT / rel, "rb") as f:
        return tomllib.load(f)


def closed_loop() -> dict[str, Any]:
    """The closed-loop paper scenario with a fault, calibration overrides, plant options, a
    vehicle override and a limit: a document that reaches every section."""
    doc = short(load("scenarios/paper_n12_closed_loop.toml"), 2.5, ["N", "1"])
    doc["fault"] = [{"fault": "can.frame_loss", "target": "GBX_SENSORS", "probability": 0.1}]
    doc["calibration"] = {
        "watchdog": {"timeout_s": 0.1},
        "shift_map": {"pedal_pct": [0.0, 25.0, 50.0, 75.0, 100.0]},
    }
    doc["plant"] = {"step": 1e-3}
    doc["vehicle"] = {"mass": 1800.0}
    doc["expect"]["limit"] = [{"signal": "p/A", "max_bar": 25.0, "after": 0.5, "before": 2.0}]
    doc["expect"]["max_jerk"] = {"max": 200.0, "after": 1.0}
    return doc


SCENARIOS = {
    "open_loop": lambda: short(load("scenarios/paper_n12.toml"), 2.5, ["N", "1"]),
    "closed_loop": closed_loop,
    "rolling": lambda: short(load("scenarios/rolling_braking_from_120.toml"), 1.5, ["5"]),
}
