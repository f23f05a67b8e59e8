"""Deviation and tolerance tubes on signals whose answer is known in closed form."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gbtest.errors import InputError
from gbtest.scoring.deviation import align, compare_traces, default_value_tol, tube

DT = 1e-3
T = np.arange(1000) * DT  # 0 .. 0.999 s


def step(t0: float) -> np.ndarray:
    return (t0 <= T).astype(float)


def test_delayed_step_needs_a_time_tolerance() -> None:
    ref, late = {"t": T, "s": step(0.5)}, {"t": T, "s": step(0.505)}
    strict = compare_traces(ref, late)["s"]
    assert not strict.tube_ok
    assert strict.violations == [pytest.approx((0.5, 0.504))]
    assert strict.max == 1.0 and 0.5 <= strict.t_max < 0.505
    assert strict.rms == pytest.approx(np.sqrt(5 / 1000))
    assert not compare_traces(ref, late, time_tol=3e-3)["s"].tube_ok  # less than the delay
    tolerant = compare_traces(ref, late, time_tol=10e-3)["s"]
    assert tolerant.tube_ok and tolerant.violations == []


def test_sine_with_offset() -> None:
    t = np.linspace(0.0, 2.0, 2001)
    y = np.sin(2 * np.pi * 3 * t)
    ref, other = {"t": t, "y": y}, {"t": t, "y": y + 0.1}
    d = compare_traces(ref, other)["y"]
    assert d.rms == pytest.approx(0.1, abs=1e-12)
    assert d.max == pytest.approx(0.1, abs=1e-12)
    assert d.tol == pytest.approx(0.02, rel=1e-6)  # default: 1 % of a range of 2
    assert not d.tube_ok and d.violations == [(0.0, 2.0)]
    assert compare_traces(ref, other, value_tol=0.15)["y"].tube_ok
    assert not compare_traces(ref, other, value_tol=0.05)["y"].tube_ok
    assert compare_traces(ref, other, value_tol=0.0, rel_tol=0.06)["y"].tube_ok  # 0.12
    assert not compare_traces(ref, other, value_tol=0.0, rel_tol=0.04)["y"].tube_ok  # 0.08


def triangle(t: np.ndarray, centre: float, half_base: float, height: float) -> np.ndarray:
    return height * np.clip(1 - np.abs(t - centre) / half_base, 0.0, None)


def test_largest_bump_is_located_with_its_half_height_window() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    base = np.cos(3 * t)
    bumps = triangle(t, 0.2, 0.05, -0.1) + triangle(t, 0.7, 0.1, 0.3)
    d = compare_traces({"t": t, "y": base}, {"t": t, "y": base + bumps}, value_tol=0.047)["y"]
    assert d.max == pytest.approx(0.3)
    assert d.t_max == pytest.approx(0.7)
    # Above half height over the middle half of the base, [0.65, 0.75].
    assert d.window == pytest.approx((0.65, 0.75), abs=1e-9)
    # Outside where |bump| > 0.047: |t - 0.2| < 0.0265 and |t - 0.7| < 0.0843, on a 1 ms grid.
    assert d.violations == [pytest.approx((0.174, 0.226)), pytest.approx((0.616, 0.784))]
    assert d.rms == pytest.approx(np.sqrt(np.mean(bumps**2)))


def test_window_reaching_the_ends_of_the_span() -> None:
    d = compare_traces({"t": T, "y": np.zeros_like(T)}, {"t": T, "y": 1.0 - T})["y"]
    assert d.t_max == 0.0 and d.max == 1.0
    assert d.window == pytest.approx((0.0, 0.5))


def test_align_on_different_grids() -> None:
    ta = np.arange(0.0, 1.0 + 1e-12, 1e-3)
    tb = np.arange(0.2, 1.3 + 1e-12, 2.5e-3)
    a = {"t": ta, "x": 2 * ta + 1}
    b = {"t": tb, "x": 3 - tb, "only_b": tb**0}
    t, aa, bb = align(a, b)
    assert t[0] == 0.2 and t[-1] == 1.0
    assert t.size == 801 and np.allclose(np.diff(t), 1e-3)  # the finer of the two steps
    assert np.allclose(aa["x"], 2 * t + 1) and np.allclose(bb["x"], 3 - t)
    assert set(bb) == {"t", "x", "only_b"} and set(aa) == {"t", "x"}
    t_coarse, _, _ = align(a, b, dt=0.01)
    assert t_coarse.size == 81


def test_align_rejects_disjoint_spans() -> None:
    with pytest.raises(InputError, match="does not overlap"):
        align({"t": T}, {"t": T + 5.0})


def test_tube_is_sliding_min_max_widened() -> None:
    t = np.arange(10) * 0.1
    y = np.array([0.0, 3, 1, 4, 1, 5, 9, 2, 6, 5])
    lo, hi = tube(t, y, value_tol=0.5, time_tol=0.2)  # +-2 samples
    want_lo = [min(y[max(0, i - 2) : i + 3]) - 0.5 for i in range(10)]
    want_hi = [max(y[max(0, i - 2) : i + 3]) + 0.5 for i in range(10)]
    assert lo.tolist() == want_lo and hi.tolist() == want_hi


def test_signals_default_to_the_shared_ones() -> None:
    ref = {"t": T, "p/A": T, "w/engine": T, "only_ref": T}
    other = {"t": T, "w/engine": T, "p/A": T + 1e-3, "only_other": T}
    out = compare_traces(ref, other)
    assert list(out) == ["p/A", "w/engine"]
    assert out["w/engine"].max == 0.0 and out["p/A"].max == pytest.approx(1e-3)


def test_per_signal_tolerance_falls_back_to_default() -> None:
    ref = {"t": T, "a": 10 * T, "b": 4 * T, "c": np.full_like(T, 7.0)}
    out = compare_traces(ref, ref, value_tol={"a": 0.5})
    assert out["a"].tol == 0.5
    assert out["b"].tol == pytest.approx(0.01 * 4 * 0.999)
    assert out["c"].tol == pytest.approx(0.07)  # constant: 1 % of its magnitude
    assert default_value_tol(np.zeros(5)) == 0.0


def test_missing_signal_names_trace_and_signal() -> None:
    with pytest.raises(InputError) as err:
        compare_traces(
            {"t": T, "p/A": T}, {"t": T, "p/B": T}, signals=["p/A"], labels=("acausal", "causal")
        )
    assert err.value.file == "causal" and err.value.field == "signal"
    assert "'p/A' is missing" in err.value.reason and "p/B" in err.value.reason
    with pytest.raises(InputError, match="no signal in common"):
        compare_traces({"t": T, "a": T}, {"t": T, "b": T})


def test_nan_only_in_one_trace_is_a_violation() -> None:
    y = np.sin(T)
    gaps = y.copy()
    gaps[100:110] = np.nan
    both = compare_traces({"t": T, "g": gaps}, {"t": T, "g": gaps})["g"]
    assert both.tube_ok and both.max == 0.0
    one = compare_traces({"t": T, "g": y}, {"t": T, "g": gaps}, time_tol=0.0)["g"]
    assert not one.tube_ok and one.violations == [pytest.approx((0.1, 0.109))]
    assert one.max == 0.0  # over the samples where both are finite


def test_to_json_is_plain() -> None:
    d = compare_traces({"t": T, "s": step(0.5)}, {"t": T, "s": step(0.505)})["s"]
    js = d.to_json()
    assert set(js) == {"rms", "max", "t_max", "window", "tube_ok", "violations", "tol"}
    back = json.loads(json.dumps(js))
    assert back["tube_ok"] is False and back["violations"] == [[0.5, pytest.approx(0.504)]]
