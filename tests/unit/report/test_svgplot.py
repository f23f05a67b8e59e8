"""SVG plots: well-formed, complete, and small for long series without losing their peaks."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from gbtest.report.svgplot import decimate, line_plot, nice_ticks, subplots

NS = "{http://www.w3.org/2000/svg}"


def parse(svg: str) -> ET.Element:
    root = ET.fromstring(svg)
    assert root.tag == f"{NS}svg"
    return root


def of_class(root: ET.Element, tag: str, cls: str) -> list[ET.Element]:
    return [e for e in root.iter(f"{NS}{tag}") if cls in (e.get("class") or "").split()]


def texts(root: ET.Element, cls: str) -> list[str]:
    return [e.text or "" for e in of_class(root, "text", cls)]


def points(line: ET.Element) -> np.ndarray:
    return np.array([[float(v) for v in p.split(",")] for p in line.get("points", "").split()])


def is_nice(step: float) -> bool:
    mantissa = step / 10 ** math.floor(math.log10(step) + 1e-9)
    return any(math.isclose(mantissa, m) for m in (1, 2, 5))


def test_line_plot_has_lines_legend_ticks_and_title() -> None:
    t = np.linspace(0.0, 2.0, 201)
    svg = line_plot(
        [("p/A", t, 1e5 * t), ("p/E", t, 2e4 * np.sin(t)), ("w/engine", t, -3e4 + 0 * t)],
        "Pressures",
        "t / s",
        "p / Pa",
    )
    root = parse(svg)
    lines = of_class(root, "polyline", "series")
    assert len(lines) == 3
    assert len({ln.get("stroke") for ln in lines}) == 3
    assert texts(root, "legend") == ["p/A", "p/E", "w/engine"]
    all_text = [e.text for e in root.iter(f"{NS}text")]
    assert {"Pressures", "t / s", "p / Pa"} <= set(all_text)
    for cls in ("xtick", "ytick"):
        values = [float(s) for s in texts(root, cls)]
        assert len(values) >= 3
        steps = np.diff(values)
        assert np.allclose(steps, steps[0]) and is_nice(abs(steps[0]))
    y_values = [float(s) for s in texts(root, "ytick")]
    assert min(y_values) <= -3e4 and max(y_values) >= 2e5  # the axis covers the data


@pytest.mark.parametrize(("lo", "hi"), [(0, 1), (0, 7.3), (-3, 5), (1e5, 2.6e6), (0.0012, 0.0031)])
def test_nice_ticks(lo: float, hi: float) -> None:
    step, ticks = nice_ticks(lo, hi, 6)
    assert is_nice(step)
    assert 2 <= len(ticks) <= 7
    assert lo - 1e-12 <= ticks[0] < lo + step and hi - step < ticks[-1] <= hi + 1e-12


def test_decimation_keeps_size_small_and_extremes() -> None:
    x = np.linspace(0.0, 10.0, 100_000)
    y = np.sin(x)
    y[54_321], y[12_345] = 5.0, -3.0  # single-sample spikes that plain subsampling would miss
    xd, yd = decimate(x, y, 700)
    assert xd.size <= 1400 and np.all(np.diff(xd) > 0)
    assert yd.max() == 5.0 and yd.min() == -3.0

    svg = line_plot([("spiky", x, y)], "long", "t / s", "y")
    assert len(svg.encode()) < 100_000
    root = parse(svg)
    (line,) = of_class(root, "polyline", "series")
    pts = points(line)
    assert len(pts) <= 2 * 800
    # Map pixel rows back to values through the y tick labels: the spikes must still be drawn.
    ticks = of_class(root, "text", "ytick")
    rows = np.array([float(e.get("y", "")) for e in ticks])
    vals = np.array([float(e.text or "") for e in ticks])
    gain, offset = np.polyfit(rows, vals, 1)
    drawn = gain * pts[:, 1] + offset
    pixel = abs(gain)
    assert drawn.max() == pytest.approx(5.0, abs=pixel)
    assert drawn.min() == pytest.approx(-3.0, abs=pixel)


def test_text_is_escaped() -> None:
    title = 'p/A <limit> & "quoted"'
    t = np.arange(3.0)
    root = parse(line_plot([("a < b & c", t, t)], title, "x\x01", "y"))
    all_text = [e.text for e in root.iter(f"{NS}text")]
    assert title in all_text and "a < b & c" in all_text and "x" in all_text


def test_shade_windows() -> None:
    t = np.linspace(0.0, 5.0, 51)
    svg = line_plot(
        [("gear", t, np.floor(t))], "g", "t", "-", shade=[(1.0, 2.0, "shift 1->2"), (8, 9, "out")]
    )
    root = parse(svg)
    (rect,) = of_class(root, "rect", "shade")
    assert texts(root, "shade") == ["shift 1->2"]
    # The frame spans 0..5 s: 1..2 s is a fifth of its width, starting a fifth of the way in.
    frame = next(e for e in root.iter(f"{NS}rect") if e.get("stroke") == "#333")
    fx, fw = float(frame.get("x", "")), float(frame.get("width", ""))
    assert float(rect.get("x", "")) == pytest.approx(fx + fw / 5, abs=0.1)
    assert float(rect.get("width", "")) == pytest.approx(fw / 5, abs=0.1)


def test_subplots_share_the_x_axis() -> None:
    t1, t2 = np.linspace(0.0, 3.0, 31), np.linspace(1.0, 4.0, 31)
    svg = subplots(
        [
            {"series": [("p/A", t1, t1), ("p/B", t1, -t1)], "ylabel": "p / Pa", "title": "A"},
            {"series": [("w/out", t2, t2**2)], "ylabel": "w / (rad/s)", "xlabel": "t / s"},
        ],
        "Shift 1->2",
    )
    root = parse(svg)
    lines = of_class(root, "polyline", "series")
    assert len(lines) == 3
    assert texts(root, "legend") == ["p/A", "p/B", "w/out"]
    # One row of x tick labels for both panels, covering the union of their times.
    xt = [float(s) for s in texts(root, "xtick")]
    assert xt[0] == 0.0 and xt[-1] == 4.0
    assert len(of_class(root, "text", "xtick")) == len(xt)
    # Same x scale: t = 1..3 s lands on the same pixel columns in both panels.
    a, b = points(lines[0]), points(lines[2])
    assert a[10, 0] == pytest.approx(b[0, 0]) and a[-1, 0] == pytest.approx(b[20, 0])
    assert float(root.get("height", "")) > 2 * 200


def test_degenerate_inputs_still_render() -> None:
    empty = np.array([])
    root = parse(line_plot([("none", empty, empty)], "empty", "x", "y"))
    assert len(of_class(root, "polyline", "series")) == 1
    const = np.full(4, 7.0)
    root = parse(
        line_plot([("c", np.arange(4.0), const), ("nan", const, const * np.nan)], "", "", "")
    )
    assert len(of_class(root, "polyline", "series")) == 2
    assert parse(subplots([], "nothing")) is not None


def test_limits_violations_events_and_named_ticks() -> None:
    t = np.linspace(0.0, 4.0, 401)
    panel = {
        "series": [("gear/actual", t, np.floor(t) - 1.0)],
        "shade": [(1.0, 2.0, "1-2", "shift"), (2.5, 3.0, "sensor.dropout", "fault")],
        "limits": [(1.5, 0.5, 3.5, "max 1.5")],
        "vlines": [(3.2, "emergency", "event")],
        "markers": [(2.2, 1.0, "worst")],
        "yticks": [(-1.0, "R"), (0.0, "N"), (1.0, "1"), (2.0, "2")],
        "xlabel": "t, s",
    }
    root = parse(subplots([panel], "named", name="scen"))  # type: ignore[list-item]
    assert root.get("data-name") == "scen" and float(root.get("data-x1", "")) == 4.0
    assert texts(root, "ytick") == ["R", "N", "1", "2"]
    kinds = {e.get("class") for e in of_class(root, "rect", "shade")}
    assert kinds == {"shade shift", "shade fault"}  # told apart by kind, and by colour
    assert len({e.get("fill") for e in of_class(root, "rect", "shade")}) == 2
    (limit,) = of_class(root, "line", "limit")
    assert limit.get("y1") == limit.get("y2") and texts(root, "limit") == ["max 1.5"]
    assert (
        len(of_class(root, "line", "event")) == 1 and len(of_class(root, "circle", "marker")) == 1
    )
    key = " ".join(e.text or "" for g in of_class(root, "g", "key") for e in g.iter(f"{NS}text"))
    assert "shift window" in key and "fault active" in key and "limit" in key
    assert "emergency program entered" in key


def test_focus_windows_keep_full_resolution_and_flats_collapse() -> None:
    t = np.linspace(0.0, 100.0, 100_001)
    y = np.sin(40 * t)
    x_all, _ = decimate(t, y, 100)
    x_focus, _ = decimate(t, y, 100, focus=[(50.0, 50.2)])
    inside = (x_focus >= 50.0) & (x_focus <= 50.2)
    assert inside.sum() == 201 and ((x_all >= 50.0) & (x_all <= 50.2)).sum() < 10
    _, flat_y = decimate(t[:300], np.r_[np.zeros(150), np.ones(150)], 100)
    assert list(flat_y) == [0.0, 0.0, 1.0, 1.0]
