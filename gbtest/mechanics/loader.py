"""Read a rotational network from TOML and refuse bad files with one line naming the element.

A network file is a set of arrays of tables, one array per element type (``[[shaft]]``,
``[[clutch]]``, ``[[planetary]]``, ...), plus optional ``[network]`` metadata, ``[[include]]``
of other network files (paths relative to the including file), and, for a gearbox, a
``[gearbox]`` table with the input and output shafts and the shift table. The field schema of
every element type lives in :data:`gbtest.mechanics.registry.ELEMENT_TYPES`; SI units
throughout.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

# The powertrain components register their element types on import.
import gbtest.mechanics.converter  # noqa: F401
from gbtest.errors import InputError
from gbtest.mechanics.engine import Engine, RoadLimits
from gbtest.mechanics.friction import FrictionElement
from gbtest.mechanics.gearbox import parse_gearbox
from gbtest.mechanics.network import Constraint, Load, Network, Shaft
from gbtest.mechanics.registry import ELEMENT_TYPES, HOUSING_NAME, BuildContext, ElementType
from gbtest.mechanics.vehicle import RoadLoad
from gbtest.memo import Memo, depends_on, memo
from gbtest.parameters import Item, Parameters, apply
from gbtest.paths import is_file, shown
from gbtest.schema import Checked, Doc, Field, check_fields, fail, label_of, read_toml
from gbtest.signals import InputRef, Signal

RESERVED = {"network", "include", "gearbox"}

# networks as loaded, their inputs unbound: each load hands out a copy (a run sets its
# elements' faults, oil temperature and inputs)
_NETWORKS: Memo[Network] = memo("network")


def _collect(path: Path, origin: str | None, seen: set[Path]) -> list[tuple[str, str, Doc, int]]:
    """All element tables of a file and its includes, as (file, type, spec, position)."""
    path = path.resolve()
    if path in seen:
        raise fail(str(path), "include", "includes itself")
    seen = seen | {path}
    depends_on(path)
    data = read_toml(path, origin)
    file = str(shown(path))
    out: list[tuple[str, str, Doc, int]] = []
    includes: Any = data.get("include", [])  # a TOML value as it is: its items are checked
    if not isinstance(includes, list):
        raise fail(file, "include", "expected an array of tables [[include]] with file = 'path'")
    for i, inc in enumerate(includes):
        if not isinstance(inc, dict) or not isinstance(inc.get("file"), str):
            raise fail(file, f"include[{i}]", "expected a table with file = 'path'")
        out += _collect(path.parent / inc["file"], file, seen)
    for type_name, arr in data.items():
        if type_name in RESERVED:
            continue
        if type_name not in ELEMENT_TYPES:
            raise fail(
                file,
                type_name,
                f"unknown element type; expected one of {', '.join(sorted(ELEMENT_TYPES))}",
            )
        if not isinstance(arr, list):
            raise fail(file, type_name, f"expected an array of tables [[{type_name}]]")
        for i, spec in enumerate(arr):
            if not isinstance(spec, dict):
                raise fail(file, f"{type_name}[{i}]", "expected a table")
            out.append((file, type_name, spec, i))
    return out


def network_fields(type_name: str) -> Mapping[str, Field] | None:
    """The fields of an element type of a network file (None: no such type)."""
    etype = ELEMENT_TYPES.get(type_name)
    return etype.fields if etype is not None else None


def network_tables(items: list[tuple[str, str, Doc, int]] | Path) -> list[Item]:
    """What a scenario's parameters may set in a network: each element of the file and of
    the files it includes, as they are written (``items``: as ``_collect`` found them, or the
    network file to collect them from)."""
    found = _collect(items, None, set()) if isinstance(items, Path) else items
    return [(t, str(sp.get("name", "")), sp) for _, t, sp, _ in found]


def _gearbox_meta(path: Path) -> tuple[str, object] | None:
    """The [gearbox] table of the file or of the first include that has one."""
    path = path.resolve()
    depends_on(path)
    data = read_toml(path, None)
    if "gearbox" in data:
        return str(shown(path)), data["gearbox"]
    includes: Any = data.get("include", [])  # checked by _collect, which has read the file
    for inc in includes:
        found = _gearbox_meta(path.parent / inc["file"])
        if found:
            return found
    return None


def load_network(
    path: str | Path,
    inputs: Mapping[str, Signal] | None = None,
    parameters: Parameters | None = None,
) -> Network:
    """Load and validate a network file; bind named inputs to the given signals.
    ``parameters``: fields of its elements that a scenario sets (``gbtest.parameters``: its
    ``[vehicle]`` and the ``network.`` paths of its ``[parameters]``).

    Loaded once per content (``gbtest.memo``): each call gets its own copy."""
    path = Path(path)
    top = str(shown(path))
    if not is_file(path):
        raise InputError(top, "", "no such network file")
    params = parameters or Parameters()
    key = (str(path.resolve()), top, params.key("network"))
    net = copy.deepcopy(_NETWORKS.get(key, lambda: _load(path, top, params)))
    for name, refs in net.meta["inputs"].items():
        if inputs and name in inputs:
            for ref in refs:
                ref.bind(inputs[name])
    return net


def _load(path: Path, top: str, params: Parameters) -> Network:
    """The network file loaded and checked, its inputs unbound."""
    items = _collect(path, None, set())
    if params.of("network"):
        tables = network_tables(items)
        set_ = apply(params.of("network"), tables, network_fields, f"the network {top}")
        items = [(f, t, new, i) for (f, t, _, i), (_, _, new) in zip(items, set_, strict=True)]
    meta_raw = read_toml(path.resolve(), None).get("network", {})
    specs: list[tuple[str, str, Checked, ElementType]] = []
    names: dict[str, str] = {}
    for file, type_name, raw, i in items:
        etype = ELEMENT_TYPES[type_name]
        checked = check_fields(file, label_of(type_name, raw, i), raw, etype.fields)
        name = checked.get("name")
        if isinstance(name, str):
            if name == HOUSING_NAME:
                raise fail(
                    file, label_of(type_name, raw, i), "'housing' is reserved for the casing"
                )
            if name in names:
                raise fail(
                    file, label_of(type_name, raw, i), f"duplicate name (also a {names[name]})"
                )
            names[name] = type_name
        specs.append((file, type_name, checked, etype))

    # Shafts, merged by rigid joints (their inertias add up).
    shafts = {spec["name"]: spec for _, type_name, spec, _ in specs if type_name == "shaft"}
    parent = {n: n for n in shafts}

    def find(x: str) -> str:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    used: set[str] = set()
    shaft_fields = ("shaft", "shaft_or_housing")
    for file, type_name, spec, etype in specs:
        for key, fd in etype.fields.items():
            if fd.kind in shaft_fields and spec.get(key) is not None:
                ref = spec[key]
                if ref == HOUSING_NAME and fd.kind == "shaft_or_housing":
                    continue
                if ref not in shafts:
                    label = f"{type_name} {spec.get('name', '')!r}".replace(" ''", "")
                    raise fail(file, f"{label}.{key}", f"unknown shaft {ref!r}")
                used.add(ref)
        if type_name == "joint":
            ra, rb = find(spec["a"]), find(spec["b"])
            if ra != rb:
                parent[rb] = ra
    for name in shafts:
        if name not in used:
            raise fail(top, f"shaft {name!r}", "is not connected to any element")

    roots: list[str] = []
    for name in shafts:
        if find(name) == name:
            roots.append(name)
    index = {name: roots.index(find(name)) for name in shafts}
    merged = []
    for r in roots:
        members = [n for n in shafts if find(n) == r]
        J = sum(shafts[m]["J"] for m in members)
        merged.append(Shaft(r, J, shafts[r]["w0"], shafts[r]["phi0"]))

    ctx = BuildContext(top, index)
    constraints: list[Constraint] = []
    loads: list[Load] = []
    friction: list[FrictionElement] = []
    for file, type_name, spec, etype in specs:
        for key, fd in etype.fields.items():
            if fd.kind == "signal":
                _register_signal(spec[key], ctx)
        if type_name == "planetary" and not 1.0 < spec["ratio"] < math.inf:
            raise fail(
                file,
                f"planetary {spec['name']!r}.ratio",
                f"expected a finite ratio > 1 (ring teeth / sun teeth), got {spec['ratio']:g}",
            )
        if type_name in ("shaft", "joint"):
            continue
        sub = BuildContext(file, index, ctx.signals, ctx.inputs, ctx.added_inertia)
        built = etype.build(spec, sub)
        for obj in built if isinstance(built, list) else [built]:
            if isinstance(obj, Constraint):
                constraints.append(obj)
            elif isinstance(obj, FrictionElement):
                friction.append(obj)
            else:  # shafts and joints, whose builders make no element, are skipped above
                loads.append(cast(Load, obj))
    _link_road(loads, friction)
    for i, extra in ctx.added_inertia.items():
        merged[i].J += extra
    meta: dict[str, Any] = {"signals": ctx.signals, "inputs": ctx.inputs}
    if isinstance(meta_raw, dict):
        meta.update({k: v for k, v in meta_raw.items() if k not in meta})
    net = Network(top, merged, index, constraints, loads, friction, meta)
    gb = _gearbox_meta(path)
    if gb is not None:
        if gb[0] == str(shown(path)):
            net.meta["gearbox"] = parse_gearbox(gb[0], gb[1], net)
        else:
            # The shift table is checked on the gearbox alone, whose degrees of freedom it counts.
            net.meta["gearbox"] = load_network(gb[0]).meta["gearbox"]
    return net


def _link_road(loads: list[Load], friction: list[FrictionElement]) -> None:
    """The engine controller's speed limiter and traction control read the vehicle's body
    and driven wheels (one vehicle)."""
    roads = [ld for ld in loads if isinstance(ld, RoadLoad)]
    if len(roads) != 1:
        return
    road = roads[0]
    if not (math.isfinite(road.speed_limit_kmh) or math.isfinite(road.traction_slip_mps)):
        return
    tyres = [e for e in friction if e.rolls and e.a == road.shaft]
    wheels = tyres[0].b if tyres else road.shaft
    for eng in (ld for ld in loads if isinstance(ld, Engine)):
        eng.road = RoadLimits(
            road.shaft, wheels, road.radius, road.speed_limit_kmh / 3.6,
            road.speed_band_kmh / 3.6, road.traction_slip_mps, road.traction_band_mps,
        )  # fmt: skip


def _register_signal(sig: Signal, ctx: BuildContext) -> None:
    ctx.signals.append(sig)
    if isinstance(sig, InputRef):
        ctx.inputs.setdefault(sig.name, []).append(sig)
    for part in getattr(sig, "parts", []):
        _register_signal(part, ctx)
