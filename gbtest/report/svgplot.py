"""Line plots as standalone SVG text, without matplotlib (the reports must not need it).

Long series are decimated to the samples holding each pixel column's min and max, so a 100k-sample
trace costs a few thousand points and still shows every spike; inside the ``focus`` windows (the
shifts, the violations) a column is as narrow as when the plot is zoomed to the window alone.
Non-finite samples are dropped (the line bridges the gap). Elements carry classes (`series`,
`legend`, `xtick`, `ytick`, `shade`, `limit`, `vline`, `marker`, `key`) so that a report's CSS, its
script, or a test, can find them.

What moves when report.html's script zooms the time axis sits in each panel's ``g.zoomed`` (drawn
with strokes that do not scale); the labels over the plot area carry their x as ``data-px``; the
root and each panel carry the scales the script needs (``data-x0`` ..., ``data-y0`` ...).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from typing import Required, TypedDict
from xml.sax.saxutils import escape

import numpy as np
import numpy.typing as npt

Series = tuple[str, np.ndarray, np.ndarray]  # label, x, y
# x0, x1, label, and optionally the kind: "shift" (default), "fault", "violation", "window"
Shade = tuple[float, float, str] | tuple[float, float, str, str]
Limit = tuple[float, float, float, str]  # y, x0, x1, label: a limit line over its window
VLine = tuple[float, str, str]  # x, label, kind ("event", "violation")
Marker = tuple[float, float, str]  # x, y, label: a violation's worst value
Array = npt.NDArray[np.float64]


class Panel(TypedDict, total=False):
    """One panel of `subplots`; only the bottom panel's `xlabel` is drawn."""

    series: Required[list[Series]]
    ylabel: str
    xlabel: str
    title: str
    shade: list[Shade] | None
    height: int  # px of the plot area; 200 if absent
    limits: list[Limit]
    vlines: list[VLine]
    markers: list[Marker]
    yticks: list[tuple[float, str]]  # ticks with names (gears, modes) instead of numbers
    # per series: (offset, {value: name}): what its values mean (a mode lane: the modes)
    names: list[tuple[float, dict[int, str]]]
    tick_font: int  # px of the y tick labels (named ones may need to be small)


PALETTE = (
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
    "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22",
)  # fmt: skip
DASHES = ("", "6 3", "2 2")  # after the palette runs out, so series stay distinct
# shade kind: fill, its opacity, the label's colour, what the key calls it
SHADES = {
    "shift": ("#f2b134", 0.20, "#8a5a00", "shift window"),
    "fault": ("#9467bd", 0.18, "#5b2a86", "fault active"),
    "window": ("#1f77b4", 0.07, "#1f4e79", "check window"),
    "violation": ("#d62728", 0.30, "#a01010", "violation"),
}
LIMIT_COLOUR, EVENT_COLOUR = "#c00000", "#000000"
FONT = 12
CHAR_W = 0.6 * FONT  # mean glyph width of a sans-serif face: enough to reserve room for text
LEFT, TOP, BOTTOM, GAP, KEY = 72, 34, 44, 26, 22
_CTRL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f]")  # not allowed anywhere in XML 1.0
NSS = 'vector-effect="non-scaling-stroke"'  # strokes keep their width when zoomed


def line_plot(
    series: list[Series],
    title: str,
    xlabel: str,
    ylabel: str,
    width: int = 800,
    height: int = 400,
    shade: list[Shade] | None = None,
) -> str:
    """One panel of lines (label, x, y) with ticks, legend and optional shaded x windows."""
    panel: Panel = {"series": series, "xlabel": xlabel, "ylabel": ylabel, "shade": shade}
    panel["height"] = max(40, height - TOP - BOTTOM)
    return subplots([panel], title, width=width)


def subplots(
    panels: list[Panel],
    title: str,
    width: int = 800,
    focus: list[tuple[float, float]] | None = None,
    name: str = "",
) -> str:
    """Panels stacked top to bottom in one SVG, sharing one x axis; ``focus``: x windows drawn
    at the resolution of a plot of the window alone; ``name``: the figure's, for the links
    that zoom it (``data-name``)."""
    xs = [s[1] for p in panels for s in p["series"]]
    xlo, xhi = _limits(xs)
    step, xticks = nice_ticks(xlo, xhi, max(2, width // 110))
    labels = [s[0] for p in panels for s in p["series"]]
    right = min(0.35 * width, 36 + CHAR_W * max((len(s) for s in labels), default=0))
    plot_w = max(40.0, width - LEFT - right)
    heights = [p.get("height", 200) for p in panels]
    kinds = _kinds(panels)
    total = TOP + sum(heights) + GAP * (len(panels) - 1) + BOTTOM + (KEY if kinds else 0)
    fid = "f" + hashlib.sha1(f"{name}|{title}".encode()).hexdigest()[:10]
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{total}" '
        f'viewBox="0 0 {width} {total}" font-family="sans-serif" font-size="{FONT}" '
        f'class="plot" id="{fid}" data-name="{_esc(name or title)}" data-x0="{xlo!r}" '
        f'data-x1="{xhi!r}" data-bx="{LEFT}" data-bw="{plot_w!r}" '
        f'data-ticks="{max(2, width // 110)}">',
        f'<rect width="{width}" height="{total}" fill="white"/>',
        f'<text x="{width / 2:.1f}" y="20" text-anchor="middle" font-size="{FONT + 2}" '
        f'font-weight="bold">{_esc(title)}</text>',
    ]
    top = float(TOP)
    for k, (p, h) in enumerate(zip(panels, heights, strict=True)):
        last = k == len(panels) - 1
        box = (float(LEFT), top, plot_w, float(h))
        out += _panel(p, box, (xlo, xhi), (step, xticks), last, focus or [], f"{fid}-{k}")
        top += h + GAP
    if kinds:
        out += _key(kinds, LEFT, top - GAP + BOTTOM + 4)
    out.append("</svg>")
    return "\n".join(out) + "\n"


def _kinds(panels: list[Panel]) -> list[str]:
    """What the key explains: the shade kinds drawn, limit lines, events, in that order."""
    got = {sh[3] if len(sh) > 3 else "shift" for p in panels for sh in p.get("shade") or []}
    out = [k for k in SHADES if k in got]
    if any(p.get("limits") for p in panels):
        out.append("limit")
    vkinds = {v[2] for p in panels for v in p.get("vlines", [])}
    out += ["event"] if "event" in vkinds else []
    out += ["violation-at"] if "violation" in vkinds else []
    return out


def _key(kinds: list[str], x: float, y: float) -> list[str]:
    out = [f'<g class="key" transform="translate({x:.1f},{y:.1f})">']
    cx = 0.0
    for k in kinds:
        if k in SHADES:
            fill, op, _, label = SHADES[k]
            out.append(f'<rect x="{cx:.1f}" y="-9" width="18" height="12" fill="{fill}" '
                       f'fill-opacity="{min(1.0, op * 2.5):.2f}" stroke="{fill}"/>')  # fmt: skip
        elif k == "limit":
            label = "limit"
            out.append(f'<line x1="{cx:.1f}" y1="-3" x2="{cx + 18:.1f}" y2="-3" '
                       f'stroke="{LIMIT_COLOUR}" stroke-width="2" '
                       'stroke-dasharray="5 3"/>')  # fmt: skip
        else:
            colour = EVENT_COLOUR if k == "event" else LIMIT_COLOUR
            label = "emergency program entered" if k == "event" else "worst value"
            out.append(f'<line x1="{cx + 9:.1f}" y1="-10" x2="{cx + 9:.1f}" y2="4" '
                       f'stroke="{colour}" stroke-width="2"/>')  # fmt: skip
        out.append(f'<text x="{cx + 22:.1f}" y="0">{_esc(label)}</text>')
        cx += 30 + CHAR_W * len(label)
    out.append("</g>")
    return out


def nice_ticks(lo: float, hi: float, max_ticks: int = 6) -> tuple[float, list[float]]:
    """A step of 1, 2 or 5 x 10^k giving at most ~max_ticks ticks, and the ticks in [lo, hi]."""
    if not hi > lo:
        raise ValueError(f"empty tick range {lo}..{hi}")
    raw = (hi - lo) / max(1, max_ticks)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw * (1 - 1e-9))
    first, last = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
    return step, [i * step for i in range(first, last + 1)]


def decimate(
    x: np.ndarray, y: np.ndarray, columns: int, focus: list[tuple[float, float]] | None = None
) -> tuple[Array, Array]:
    """Finite samples, reduced (if more than 4 per column) to each column's min and max sample;
    inside each ``focus`` window, to as many columns again across the window alone. Runs of
    equal values keep their ends only."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if x.size <= 4 * columns:
        return _flats_dropped(x, y)
    parts = [_columns(x, y, columns)]
    for a, b in focus or []:
        inside = np.flatnonzero((x >= a) & (x <= b))
        if inside.size > 4 * columns:
            parts.append(inside[_columns(x[inside], y[inside], columns)])
        else:
            parts.append(inside)
    idx = np.unique(np.concatenate(parts))
    return _flats_dropped(x[idx], y[idx])


def _columns(x: Array, y: Array, columns: int) -> np.ndarray:
    """The indices of each column's min and max sample, in sample order."""
    if x.size <= 4 * columns:
        return np.arange(x.size)
    x0, span = x.min(), (x.max() - x.min()) or 1.0
    col = np.minimum(((x - x0) / span * columns).astype(np.int64), columns - 1)
    order = np.lexsort((y, col))  # by column, then by value: a column's min first, max last
    c = col[order]
    starts = np.flatnonzero(np.r_[True, c[1:] != c[:-1]])
    ends = np.r_[starts[1:], c.size] - 1
    return np.unique(np.concatenate((order[starts], order[ends])))  # back in sample order


def _flats_dropped(x: Array, y: Array) -> tuple[Array, Array]:
    """Without the samples inside a run of equal values (a held gear, a mode, a plateau)."""
    if y.size < 3:
        return x, y
    inner = np.r_[False, (y[1:-1] == y[:-2]) & (y[1:-1] == y[2:]), False]
    return x[~inner], y[~inner]


def _panel(
    p: Panel,
    box: tuple[float, float, float, float],
    xr: tuple[float, float],
    xt: tuple[float, list[float]],
    last: bool,
    focus: list[tuple[float, float]],
    pid: str,
) -> list[str]:
    bx, by, bw, bh = box
    series = [(label, *decimate(x, y, int(bw), focus)) for label, x, y in p["series"]]
    limits = p.get("limits", [])
    named = p.get("yticks", [])
    ylo, yhi = _limits([s[2] for s in series] + [np.array([lim[0] for lim in limits])]
                       + [np.array([v for v, _ in named])])  # fmt: skip
    ystep, _ = nice_ticks(ylo, yhi, max(2, int(bh // 40)))
    # The y range is rounded out to whole steps, so the lines never touch an unlabelled edge.
    first, last_tick = math.floor(ylo / ystep + 1e-9), math.ceil(yhi / ystep - 1e-9)
    ylo, yhi = first * ystep, last_tick * ystep
    yticks = [(i * ystep, _fmt(i * ystep, ystep)) for i in range(first, last_tick + 1)]
    if named:
        pad = 0.5 * (max(v for v, _ in named) - min(v for v, _ in named)) / max(1, len(named))
        ylo, yhi = min(v for v, _ in named) - (pad or 0.5), max(v for v, _ in named) + (pad or 0.5)
        yticks = list(named)
    xlo, xhi = xr

    def px(v: Array | float) -> Array:
        return bx + (np.asarray(v, dtype=float) - xlo) / (xhi - xlo) * bw

    def py(v: Array | float) -> Array:
        return by + bh - (np.asarray(v, dtype=float) - ylo) / (yhi - ylo) * bh

    names = p.get("names", [])
    out: list[str] = [
        f'<g class="panel" data-by="{by:.1f}" data-bh="{bh:.1f}" data-y0="{ylo!r}" '
        f'data-y1="{yhi!r}" data-ylabel="{_esc(p.get("ylabel", ""))}">',
        f'<clipPath id="{pid}"><rect x="{bx:.1f}" y="{by:.1f}" width="{bw:.1f}" '
        f'height="{bh:.1f}"/></clipPath>',
    ]
    if p.get("title"):
        out.append(f'<text x="{bx:.1f}" y="{by - 6:.1f}">{_esc(p.get("title", ""))}</text>')
    font = f' font-size="{p["tick_font"]}"' if "tick_font" in p else ""
    for v, label in yticks:
        y = float(py(v))
        out.append(
            f'<line x1="{bx:.1f}" y1="{y:.1f}" x2="{bx + bw:.1f}" y2="{y:.1f}" stroke="#ddd"/>'
            f'<text class="ytick" x="{bx - 6:.1f}" y="{y:.1f}" dy="0.35em" '
            f'text-anchor="end"{font}>{_esc(label)}</text>'
        )
    grid = [f'<line x1="{float(px(v)):.1f}" y1="{by:.1f}" x2="{float(px(v)):.1f}" '
            f'y2="{by + bh:.1f}" stroke="#ddd"/>' for v in xt[1]]  # fmt: skip
    out.append(f'<g class="xgrid">{"".join(grid)}</g>')
    zoomed: list[str] = []  # what zooming stretches
    labels: list[str] = []  # what it moves: text and markers over the plot area, by data-px
    for sh in p.get("shade") or []:
        x0, x1, label = sh[0], sh[1], sh[2]
        kind = sh[3] if len(sh) > 3 else "shift"
        fill, opacity, ink, _ = SHADES.get(kind, SHADES["shift"])
        a, b = max(min(x0, x1), xlo), min(max(x0, x1), xhi)
        if b < a:
            continue  # outside the plotted range
        xa, xb = float(px(a)), float(px(b))
        zoomed.append(
            f'<rect class="shade {kind}" x="{xa:.2f}" y="{by:.1f}" width="{max(xb - xa, 0.5):.2f}" '
            f'height="{bh:.1f}" fill="{fill}" fill-opacity="{opacity}"/>'
        )
        row = {"shift": 12, "fault": 24, "window": 36, "violation": 48}.get(kind, 12)
        if label:
            labels.append(
                f'<text class="shade {kind}" x="{xa + 3:.1f}" data-px="{xa + 3:.2f}" '
                f'y="{by + row:.1f}" font-size="{FONT - 2}" fill="{ink}">{_esc(label)}</text>'
            )
    for y_lim, x0, x1, label in limits:
        a, b = max(x0, xlo), min(x1, xhi)
        if b < a:
            continue
        y = float(py(y_lim))
        zoomed.append(
            f'<line class="limit" x1="{float(px(a)):.2f}" y1="{y:.1f}" x2="{float(px(b)):.2f}" '
            f'y2="{y:.1f}" stroke="{LIMIT_COLOUR}" stroke-width="1.5" stroke-dasharray="6 3" '
            f"{NSS}/>"
        )
        labels.append(
            f'<text class="limit" x="{float(px(a)) + 3:.1f}" data-px="{float(px(a)) + 3:.2f}" '
            f'y="{y - 4 if y - 4 > by + 10 else y + 12:.1f}" font-size="{FONT - 2}" '
            f'fill="{LIMIT_COLOUR}">{_esc(label)}</text>'
        )
    for k, (label, sx, sy) in enumerate(series):
        colour, dash = PALETTE[k % len(PALETTE)], DASHES[(k // len(PALETTE)) % len(DASHES)]
        style = f' stroke-dasharray="{dash}"' if dash else ""
        pts = " ".join(f"{a:.2f},{b:.1f}" for a, b in zip(px(sx), py(sy), strict=True))
        meaning = ""
        if k < len(names) and names[k][1]:
            said = json.dumps({str(v): n for v, n in names[k][1].items()})
            meaning = f' data-offset="{names[k][0]!r}" data-names="{_esc(said)}"'
        zoomed.append(
            f'<polyline class="series" fill="none" stroke="{colour}" stroke-width="1.5"'
            f'{style} stroke-linejoin="round" {NSS} data-label="{_esc(label)}"{meaning} '
            f'points="{pts}"/>'
        )
    for x, label, kind in p.get("vlines", []):
        if not xlo <= x <= xhi:
            continue
        colour = EVENT_COLOUR if kind == "event" else LIMIT_COLOUR
        xv = float(px(x))
        zoomed.append(
            f'<line class="vline {kind}" x1="{xv:.2f}" y1="{by:.1f}" x2="{xv:.2f}" '
            f'y2="{by + bh:.1f}" stroke="{colour}" stroke-width="1.5" {NSS}/>'
        )
        if label:
            labels.append(
                f'<text class="vline {kind}" x="{xv + 3:.1f}" data-px="{xv + 3:.2f}" '
                f'y="{by + bh - 4:.1f}" font-size="{FONT - 2}" fill="{colour}">{_esc(label)}</text>'
            )
    for x, y_val, label in p.get("markers", []):
        if not xlo <= x <= xhi:
            continue
        xm, ym = float(px(x)), float(np.clip(py(y_val), by, by + bh))
        labels.append(
            f'<circle class="marker" cx="{xm:.2f}" data-px="{xm:.2f}" cy="{ym:.1f}" r="4" '
            f'fill="none" stroke="{LIMIT_COLOUR}" stroke-width="2"><title>{_esc(label)}</title>'
            "</circle>"
        )
    clip = f'clip-path="url(#{pid})"'
    out.append(f'<g {clip}><g class="zoomed">{"".join(zoomed)}</g></g>')
    out.append(f'<g class="labels" {clip}>{"".join(labels)}</g>')
    out.append(
        f'<rect class="frame" x="{bx:.1f}" y="{by:.1f}" width="{bw:.1f}" height="{bh:.1f}" '
        'fill="none" stroke="#333"/>'
    )
    for k, (label, _, _) in enumerate(series):
        colour, dash = PALETTE[k % len(PALETTE)], DASHES[(k // len(PALETTE)) % len(DASHES)]
        style = f' stroke-dasharray="{dash}"' if dash else ""
        ly = by + 10 + 16 * k
        out.append(
            f'<line x1="{bx + bw + 10:.1f}" y1="{ly:.1f}" x2="{bx + bw + 28:.1f}" y2="{ly:.1f}" '
            f'stroke="{colour}" stroke-width="2"{style}/>'
            f'<text class="legend" x="{bx + bw + 32:.1f}" y="{ly:.1f}" dy="0.35em">'
            f"{_esc(label)}</text>"
        )
    cy = by + bh / 2
    out.append(
        f'<text x="{bx - 56:.1f}" y="{cy:.1f}" text-anchor="middle" '
        f'transform="rotate(-90 {bx - 56:.1f} {cy:.1f})">{_esc(p.get("ylabel", ""))}</text>'
    )
    if last:
        ticks = [f'<text class="xtick" x="{float(px(v)):.1f}" y="{by + bh + 16:.1f}" '
                 f'text-anchor="middle">{_fmt(v, xt[0])}</text>' for v in xt[1]]  # fmt: skip
        out.append(f'<g class="xticks" data-y="{by + bh + 16:.1f}">{"".join(ticks)}</g>')
    if last and p.get("xlabel"):
        out.append(
            f'<text x="{bx + bw / 2:.1f}" y="{by + bh + 36:.1f}" text-anchor="middle">'
            f"{_esc(p.get('xlabel', ''))}</text>"
        )
    out.append(f'<rect class="hit" x="{bx:.1f}" y="{by:.1f}" width="{bw:.1f}" '
               f'height="{bh:.1f}" fill="transparent"/>')  # fmt: skip
    out.append("</g>")
    return out


def _limits(arrays: list[np.ndarray]) -> tuple[float, float]:
    """Finite min and max over all arrays, widened when empty or a single value."""
    finite = [a[np.isfinite(a)] for a in (np.asarray(v, dtype=float) for v in arrays)]
    finite = [a for a in finite if a.size]
    if not finite:
        return 0.0, 1.0
    lo = float(min(a.min() for a in finite))
    hi = float(max(a.max() for a in finite))
    if hi > lo:
        return lo, hi
    pad = 0.1 * abs(lo) or 1.0
    return lo - pad, hi + pad


def _fmt(v: float, step: float) -> str:
    if abs(v) < step * 1e-6:
        return "0"
    if abs(v) >= 1e6 or step < 1e-4:
        return f"{v:.4g}"
    return f"{v:.{max(0, -math.floor(math.log10(step) + 1e-9))}f}"


def _esc(s: str) -> str:
    return escape(_CTRL.sub("", s), {'"': "&quot;"})
