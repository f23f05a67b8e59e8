"""Time signals: values against the MSL Blocks.Sources definitions and exact event instants."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from gbtest.errors import InputError
from gbtest.signals import Constant, Pulse, Ramp, Sine, Step, Sum, Table, parse_signal


def test_sine_zero_crossings_are_exact() -> None:
    s = Sine(amplitude=1.0, f=0.2, phase=math.pi / 2)  # cos(0.4 pi t): zero at 1.25 s, 3.75 s
    z = s.zero_crossings(0.0, 5.0)
    assert z == pytest.approx([1.25, 3.75], abs=1e-12)
    assert all(abs(s.value(t)) < 1e-12 for t in z)
    offset = Sine(amplitude=2.0, f=1.0, offset=1.0)  # 1 + 2 sin(2 pi t) = 0 at t = 7/12, 11/12
    assert offset.zero_crossings(0.0, 1.0) == pytest.approx([7 / 12, 11 / 12], abs=1e-12)
    assert Sine(amplitude=1.0, offset=2.0).zero_crossings(0.0, 10.0) == []


def test_step_ramp_pulse_take_the_right_hand_value_at_their_events() -> None:
    assert Step(2.0, offset=1.0, start_time=0.4).value(0.4) == 3.0
    r = Ramp(height=-1.0, duration=0.1, offset=1.0, start_time=2.0)
    assert r.value(2.1) == 0.0 and r.value(2.05) == pytest.approx(0.5)
    assert r.discontinuities(0.0, 5.0) == [2.0, 2.1]
    assert r.zero_crossings(0.0, 5.0) == []  # reaches zero at its end, a discontinuity already
    p = Pulse(amplitude=1.0, width=50.0, period=1.3, start_time=0.3)
    assert p.discontinuities(0.0, 2.0) == pytest.approx([0.3, 0.95, 1.6])
    assert p.value(0.3) == 1.0 and p.value(0.95) == 0.0 and p.value(1.7) == 1.0


def test_table_and_sum() -> None:
    tb = Table([0.0, 1.0, 2.0], [-1.0, 1.0, 1.0])
    assert tb.value(0.5) == 0.0 and tb.value(5.0) == 1.0
    assert tb.zero_crossings(0.0, 2.0) == pytest.approx([0.5])
    s = Sum([Ramp(height=2.0, duration=1.0), Step(-1.0, start_time=0.0)])
    assert s.zero_crossings(0.0, 1.0) == pytest.approx([0.5], abs=1e-9)


def _scanned(ts: list[float], ys: list[float], t: float) -> float:
    """A table's value from its segment found by a scan: the last point at or before t and
    the next (the ends held; a NaN instant reads the first pair, as Table.value's bisection
    in Python did)."""
    if t < ts[0]:
        return ys[0]
    if t >= ts[-1]:
        return ys[-1]
    lo = max((i for i, x in enumerate(ts) if x <= t), default=0)
    hi = min(lo + 1, len(ts) - 1)
    if ts[hi] == ts[lo]:
        return ys[hi]
    return ys[lo] + (ys[hi] - ys[lo]) * (t - ts[lo]) / (ts[hi] - ts[lo])


def test_a_table_reads_the_segment_a_scan_finds_to_the_bit() -> None:
    """Steps (a time twice), instants on a point and next to one, the ends, NaN."""
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 7, 40):
        ts = np.sort(rng.choice(np.arange(0.0, 10.0, 0.5), n)).tolist()  # with repeats
        ys = rng.normal(size=n).tolist()
        table = Table(ts, ys)
        probes = [*ts, *(np.nextafter(x, 20.0) for x in ts), *(np.nextafter(x, -1.0) for x in ts),
                  *rng.uniform(-1.0, 11.0, 200), math.nan, -0.0]  # fmt: skip
        for t in map(float, probes):
            want, got = _scanned(ts, ys, t), table.value(t)
            assert got == want or (math.isnan(got) and math.isnan(want)), (ts, t)


def test_a_sum_with_a_sine_finds_the_sines_own_crossings() -> None:
    # The MSL CoupledClutches normal force written as a list: the same instants as the sine.
    sine = Sine(amplitude=1.0, f=0.2, phase=math.pi / 2)
    listed = Sum([sine, Constant(0.0)])
    assert listed.zero_crossings(0.0, 5.0) == pytest.approx([1.25, 3.75], abs=1e-12)
    offset = Sum([Sine(amplitude=2.0, f=1.0), Constant(1.0)])
    assert offset.zero_crossings(0.0, 1.0) == pytest.approx([7 / 12, 11 / 12], abs=1e-12)


def test_a_sum_of_a_sine_and_a_ramp_against_a_dense_sign_scan() -> None:
    # sin(2 pi t) + t/2 crosses zero four times in (0, 5]: two roots lie within a tenth of a
    # period of each other, which a scan between the kinks alone (t = 0, 4) cannot see.
    s = Sum([Sine(amplitude=1.0, f=1.0), Ramp(height=2.0, duration=4.0)])
    got = s.zero_crossings(0.0, 5.0)
    ts = np.linspace(1e-9, 5.0, 2_000_001)
    v = s.sample(ts)
    flips = ts[np.nonzero(np.diff(np.sign(v)))[0]]
    assert len(got) == len(flips) == 4
    assert got == pytest.approx(list(flips), abs=5e-6)
    assert all(abs(s.value(t)) < 1e-9 for t in got)


def test_a_sum_that_only_touches_zero_reports_the_touch() -> None:
    # sin(6 pi t) + sin(2 pi t) has a double root at t = 1/4: it reaches zero without a
    # change of sign, where an element would be free for an instant.
    s = Sum([Sine(amplitude=1.0, f=3.0), Sine(amplitude=1.0, f=1.0)])
    got = s.zero_crossings(0.0, 0.4)
    assert any(abs(t - 0.25) < 1e-6 for t in got), got
    # A jump through zero is a discontinuity, not a crossing.
    jump = Sum([Constant(1.0), Step(-2.0, start_time=0.3)])
    assert jump.zero_crossings(0.0, 1.0) == []


def test_parse_signal_refuses_bad_fields() -> None:
    with pytest.raises(InputError, match=r"f.yaml: x.duration: a ramp needs a duration > 0"):
        parse_signal({"type": "ramp", "duration": 0.0}, "f.yaml", "x")
    with pytest.raises(InputError, match="unknown field for a step signal"):
        parse_signal({"type": "step", "hight": 1}, "f", "x")
    with pytest.raises(InputError, match=r"x\.f: expected a finite number"):
        parse_signal({"type": "sine", "f": "fast"}, "f", "x")


@pytest.mark.parametrize(
    "spec,where",
    [
        (math.nan, "x"),
        ({"type": "table", "times": [0.0, math.inf], "values": [0.0, 1.0]}, "x.times"),
        ({"type": "table", "times": [0.0, 1.0], "values": [0.0, math.nan]}, "x.values"),
        ({"type": "step", "height": -math.inf}, "x.height"),
        ({"type": "input", "name": "pedal", "default": math.nan}, "x.default"),
        ([1.0, {"type": "ramp", "offset": math.nan}], "x[1].offset"),
        ({"type": ["table"]}, "x.type"),  # not a name at all (it once raised TypeError)
    ],
)
def test_parse_signal_refuses_non_finite_numbers(spec: object, where: str) -> None:
    with pytest.raises(InputError, match=rf"f: {re.escape(where)}: "):
        parse_signal(spec, "f", "x")
