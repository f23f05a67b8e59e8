"""Circuit files refused with one line; the centrifugal pressure against its closed form."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from support import REFERENCE

from gbtest.errors import InputError
from gbtest.hydraulics.circuit import Centrifugal, load_circuit

GOOD = (REFERENCE / "hydraulics" / "zf5hp24.toml").read_text()


def _edit(old: str, new: str) -> str:
    assert old in GOOD, old
    return GOOD.replace(old, new, 1)


BAD = {
    "unknown_component": (GOOD + '\n[[accumulator]]\nname = "acc"\n', "accumulator: unknown"),
    "missing_field": (_edit("displacement = 16e-6", "# none"), "pump 'pump': missing field"),
    "unknown_node": (_edit('supply = "pilot"\nout = "eds1"', 'supply = "pilot2"\nout = "eds1"'),
                     "eds 'EDS1': node 'pilot2' has no volume"),
    "bad_characteristic": (_edit('characteristic = "falling"', 'characteristic = "down"'),
                           "eds 'EDS1'.characteristic: expected rising or falling"),
    "routing_gap": (_edit('"111" = { A = "ch1", F = "ch3" }\n', ""),
                    "routing.D.111: every MV state needs a routing table"),
    "routing_channel": (_edit('"000" = { A = "ch1", D = "ch2", B = "ch3" }',
                              '"000" = { A = "ch9", D = "ch2", B = "ch3" }'),
                        "channel 'ch9' is no valve output"),
    "negative_area": (_edit("area = 100e-4 ", "area = -100e-4 "),
                      "cylinder 'A'.area: expected a value > 0"),
    "centrifugal_radii": (_edit("r_outer = 0.090, r_inner = 0.060",
                                "r_outer = 0.05, r_inner = 0.060"),
                          "cylinder 'A'.centrifugal: r_outer must exceed r_inner"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_circuit_file_one_line(case: str, tmp_path: Path) -> None:
    text, message = BAD[case]
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(InputError) as exc:
        load_circuit(path)
    line = str(exc.value)
    assert "\n" not in line and str(path) in line and message in line, line


def test_centrifugal_pressure_closed_form_and_switch() -> None:
    cf = Centrifugal("IN", 0.09, 0.06, True)
    w = 4000 * 2 * math.pi / 60
    p, dp = cf.pressure(850.0, w)
    assert p == pytest.approx(850.0 * w**2 * (0.09**2 - 0.06**2) / 2)
    assert p == pytest.approx(3.4e5, rel=0.03)  # docs/hydraulics.md §1.4: 3.4 bar at 4000 rpm
    assert dp == pytest.approx(2 * p / w)
    assert Centrifugal("IN", 0.09, 0.06, False).pressure(850.0, w) == (0.0, 0.0)
    circ = load_circuit(REFERENCE / "hydraulics" / "zf5hp24.toml")
    # the rotating clutches carry the term, switched off: balance chambers are assumed
    assert {c.name for c in circ.cylinders if c.centrifugal} == {"A", "B", "C"}
    assert not any(c.centrifugal.enabled for c in circ.cylinders if c.centrifugal)
