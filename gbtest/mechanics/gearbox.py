"""The shift table of a gearbox network and the kinematics of each gear, from the topology.

For every gear the engaged elements are added as constraints (``w_b - w_a = 0``) to the fixed
kinematic rows (planetary sets, gears); with the input speed set to 1 rad/s the speeds of all
members follow from one linear solve. The ratio ``w_in / w_out`` and the slip of every open
element are read off that solution, never typed in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gbtest.errors import InputError
from gbtest.mechanics.friction import STUCK
from gbtest.mechanics.network import Network


@dataclass
class Gear:
    name: str
    elements: list[str]
    neutral: bool = False


@dataclass
class GearKinematics:
    name: str
    elements: list[str]
    ratio: float | None  # w_in / w_out; None in neutral
    speeds: dict[str, float]  # member speeds per unit input speed (driving gears)
    slip: dict[str, float]  # w_b - w_a of each open element per unit input speed
    dof: int


@dataclass
class Gearbox:
    file: str
    input: str
    output: str
    gears: dict[str, Gear]
    kinematics: dict[str, GearKinematics]

    def ratio(self, gear: str) -> float:
        r = self.kinematics[gear].ratio
        if r is None:
            raise KeyError(f"gear {gear} has no ratio")
        return r

    def engaged(self, gear: str) -> list[str]:
        return list(self.gears[gear].elements)


def _members(net: Network, names: list[str]) -> set[int]:
    return {net.element_index(n) for n in names}


def analyse_gear(net: Network, gear: Gear, inp: int, out: int) -> GearKinematics:
    """Solve the kinematics of one gear; raise ValueError with the reason if it is ill-posed."""
    n = net.n
    engaged = _members(net, gear.elements)
    rows = [net.constraint_row(c.coefs) for c in net.constraints]
    rows += [net.friction_row(net.friction[k]) for k in sorted(engaged)]
    G = np.array(rows, dtype=float).reshape(len(rows), n)
    rank = int(np.linalg.matrix_rank(G)) if len(rows) else 0
    dof = n - rank
    if gear.neutral:
        if dof != 2:
            raise ValueError(f"a neutral gear must leave 2 degrees of freedom, this leaves {dof}")
        return GearKinematics(gear.name, gear.elements, None, {}, {}, dof)
    if dof != 1:
        what = "locks the gearbox" if dof == 0 else "leaves the output undetermined"
        raise ValueError(f"{what}: {dof} degrees of freedom, expected 1")
    e_in = np.zeros(n)
    e_in[inp] = 1.0
    A = np.vstack([G, e_in])
    b = np.zeros(A.shape[0])
    b[-1] = 1.0
    if np.linalg.matrix_rank(A) < n:
        raise ValueError("the input shaft is held: its speed cannot be set")
    w, *_ = np.linalg.lstsq(A, b, rcond=None)
    if abs(w[out]) < 1e-12:
        raise ValueError("the output is held in this gear")
    wl = w.tolist()
    speeds = {name: float(w[i]) for name, i in net.index.items()}
    slip = {e.name: float(e.w_rel(wl)) for k, e in enumerate(net.friction) if k not in engaged}
    return GearKinematics(gear.name, gear.elements, float(1.0 / w[out]), speeds, slip, dof)


def parse_gearbox(file: str, table: object, net: Network) -> Gearbox:
    """Validate the [gearbox] table against the network and solve every gear."""
    if not isinstance(table, dict):
        raise InputError(file, "gearbox", "expected a table with input, output and gears")
    for key in ("input", "output"):
        if not isinstance(table.get(key), str) or table[key] not in net.index:
            raise InputError(file, f"gearbox.{key}", "expected the name of a shaft")
    gears_raw = table.get("gears")
    if not isinstance(gears_raw, dict) or not gears_raw:
        raise InputError(file, "gearbox.gears", "expected a table of gears")
    unknown = set(table) - {"input", "output", "gears"}
    if unknown:
        raise InputError(file, f"gearbox.{sorted(unknown)[0]}", "unknown field")
    known = {e.name for e in net.friction} | {e.freewheel for e in net.friction if e.freewheel}
    gears: dict[str, Gear] = {}
    for name, g in gears_raw.items():
        where = f"gearbox.gears.{name}"
        neutral_flag = isinstance(g, dict) and g.get("neutral") is True
        if not (name == "R" or name.isdigit() or neutral_flag):
            raise InputError(
                file, where, "a gear is named R, a number (1, 2, ...), or is neutral = true"
            )
        if not isinstance(g, dict) or not isinstance(g.get("elements"), list):
            raise InputError(file, where, "expected { elements = [...] }")
        for el in g["elements"]:
            if not isinstance(el, str) or el not in known:
                raise InputError(file, f"{where}.elements", f"unknown shift element {el!r}; "
                                 f"expected one of {', '.join(sorted(known))}")  # fmt: skip
        neutral = g.get("neutral", False)
        if not isinstance(neutral, bool):
            raise InputError(file, f"{where}.neutral", "expected true or false")
        gears[name] = Gear(name, list(g["elements"]), neutral)
    inp, out = net.index[table["input"]], net.index[table["output"]]
    kin: dict[str, GearKinematics] = {}
    for name, gear in gears.items():
        try:
            kin[name] = analyse_gear(net, gear, inp, out)
        except ValueError as exc:
            raise InputError(file, f"gear {name!r}", str(exc)) from None
    return Gearbox(file, table["input"], table["output"], gears, kin)


def gearbox_of(net: Network) -> Gearbox:
    gb = net.meta.get("gearbox")
    if not isinstance(gb, Gearbox):
        raise InputError(net.file, "gearbox", "this network has no [gearbox] table")
    return gb


NO_GEAR = np.nan  # gear/actual while no gear's elements are all stuck (shifting)


def gear_order(net: Network, gb: Gearbox) -> list[tuple[list[int], float]]:
    """The gears as gear_numbers tries them: each one's elements (their indices) and its
    code, driving gears first, the ones with more elements first."""
    order = sorted(gb.gears.values(), key=lambda g: (g.neutral, -len(g.elements)))
    return [
        (
            [net.element_index(e) for e in g.elements],
            -1.0 if g.name == "R" else 0.0 if g.neutral else float(g.name),  # names checked
        )
        for g in order
    ]


def gear_codes(net: Network, gb: Gearbox) -> np.ndarray:
    """gear/actual by the set of stuck elements, a bit mask (element k's bit 1 << k): the code
    of the first gear in ``gear_order`` whose elements are all stuck (R = -1, N = 0, NaN while
    shifting). The causal kernel records each row's code from it."""
    masks = np.arange(1 << len(net.friction), dtype=np.int64)
    codes = np.full(len(masks), NO_GEAR)
    for cols, code in reversed(gear_order(net, gb)):  # the first that holds is written last
        need = sum(1 << k for k in cols)
        codes[(masks & need) == need] = code
    return codes


def gear_numbers(modes: np.ndarray, net: Network, gb: Gearbox) -> np.ndarray:
    """gear/actual per sample of the modes (a column per element): ``gear_codes`` of each
    sample's stuck elements."""
    bits = np.left_shift(1, np.arange(modes.shape[1], dtype=np.int64))
    masks = (np.asarray(modes) == STUCK).astype(np.int64) @ bits
    codes: np.ndarray = gear_codes(net, gb)[masks]
    return codes
