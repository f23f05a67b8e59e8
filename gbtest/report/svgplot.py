"""Line plots as standalone SVG text, without matplotlib (the reports must not need it).

Long series are decimated to the samples holding each pixel column's min and max, so a 100k-sample
trace costs a few thousand points and still shows every spike. Non-finite samples are dropped (the
line bridges the gap). Elements carry classes (`series`, `legend`, `xtick`, `ytick`, `shade`) so
that a report's CSS, or a test, can find them.
"""

from __future__ import annotations

import math
import re
from typing import Required, TypedDict
from xml.sax.saxutils import escape

import numpy as np
import numpy.typing as npt

Series = tuple[str, np.ndarray, np.ndarray]  # label, x, y
Shade = tuple[float, float, str]  # x0, x1, label
Array = npt.NDArray[np.float64]


class Panel(TypedDict, total=False):
    """One panel of `subplots`; only the bottom panel's `xlabel` is drawn."""

    series: Required[list[Series]]
    ylabel: str
    xlabel: str
    title: str
    shade: list[Shade] | None
    height: int  # px of the plot area; 200 if absent


PALETTE = (
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
    "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22",
)  # fmt: skip
DASHES = ("", "6 3", "2 2")  # after the palette runs out, so series stay distinct
FONT = 12
CHAR_W = 0.6 * FONT  # mean glyph width of a sans-serif face: enough to reserve room for text
LEFT, TOP, BOTTOM, GAP = 72, 34, 44, 26
_CTRL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f]")  # not allowed anywhere in XML 1.0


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


def subplots(panels: list[Panel], title: str, width: int = 800) -> str:
    """Panels stacked top to bottom in one SVG, sharing one x axis."""
    xs = [s[1] for p in panels for s in p["series"]]
    xlo, xhi = _limits(xs)
    step, xticks = nice_ticks(xlo, xhi, max(2, width // 110))
    labels = [s[0] for p in panels for s in p["series"]]
    right = min(0.35 * width, 36 + CHAR_W * max((len(s) for s in labels), default=0))
    plot_w = max(40.0, width - LEFT - right)
    heights = [p.get("height", 200) for p in panels]
    total = TOP + sum(heights) + GAP * (len(panels) - 1) + BOTTOM
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{total}" '
        f'viewBox="0 0 {width} {total}" font-family="sans-serif" font-size="{FONT}">',
        f'<rect width="{width}" height="{total}" fill="white"/>',
        f'<text x="{width / 2:.1f}" y="20" text-anchor="middle" font-size="{FONT + 2}" '
        f'font-weight="bold">{_esc(title)}</text>',
    ]
    top = float(TOP)
    for k, (p, h) in enumerate(zip(panels, heights, strict=True)):
        last = k == len(panels) - 1
        box = (float(LEFT), top, plot_w, float(h))
        out += _panel(p, box, (xlo, xhi), (step, xticks), last)
        top += h + GAP
    out.append("</svg>")
    return "\n".join(out) + "\n"


def nice_ticks(lo: float, hi: float, max_ticks: int = 6) -> tuple[float, list[float]]:
    """A step of 1, 2 or 5 x 10^k giving at most ~max_ticks ticks, and the ticks in [lo, hi]."""
    if not hi > lo:
        raise ValueError(f"empty tick range {lo}..{hi}")
    raw = (hi - lo) / max(1, max_ticks)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw * (1 - 1e-9))
    first, last = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
    return step, [i * step for i in range(first, last + 1)]


def decimate(x: np.ndarray, y: np.ndarray, columns: int) -> tuple[Array, Array]:
    """Finite samples, reduced (if more than 4 per column) to each column's min and max sample."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if x.size <= 4 * columns:
        return x, y
    x0, span = x.min(), (x.max() - x.min()) or 1.0
    col = np.minimum(((x - x0) / span * columns).astype(np.int64), columns - 1)
    order = np.lexsort((y, col))  # by column, then by value: a column's min first, max last
    c = col[order]
    starts = np.flatnonzero(np.r_[True, c[1:] != c[:-1]])
    ends = np.r_[starts[1:], c.size] - 1
    idx = np.unique(np.concatenate((order[starts], order[ends])))  # back in sample order
    return x[idx], y[idx]


def _panel(
    p: Panel,
    box: tuple[float, float, float, float],
    xr: tuple[float, float],
    xt: tuple[float, list[float]],
    last: bool,
) -> list[str]:
    bx, by, bw, bh = box
    series = [(label, *decimate(x, y, int(bw))) for label, x, y in p["series"]]
    ylo, yhi = _limits([s[2] for s in series])
    ystep, _ = nice_ticks(ylo, yhi, max(2, int(bh // 40)))
    # The y range is rounded out to whole steps, so the lines never touch an unlabelled edge.
    first, last_tick = math.floor(ylo / ystep + 1e-9), math.ceil(yhi / ystep - 1e-9)
    ylo, yhi = first * ystep, last_tick * ystep
    yticks = [i * ystep for i in range(first, last_tick + 1)]
    xlo, xhi = xr

    def px(v: Array | float) -> Array:
        return bx + (np.asarray(v, dtype=float) - xlo) / (xhi - xlo) * bw

    def py(v: Array | float) -> Array:
        return by + bh - (np.asarray(v, dtype=float) - ylo) / (yhi - ylo) * bh

    out: list[str] = []
    if p.get("title"):
        out.append(f'<text x="{bx:.1f}" y="{by - 6:.1f}">{_esc(p.get("title", ""))}</text>')
    for x0, x1, label in p.get("shade") or []:
        a, b = max(min(x0, x1), xlo), min(max(x0, x1), xhi)
        if b < a:
            continue  # outside the plotted range
        xa, xb = float(px(a)), float(px(b))
        out.append(
            f'<rect class="shade" x="{xa:.1f}" y="{by:.1f}" width="{xb - xa:.1f}" '
            f'height="{bh:.1f}" fill="#f2b134" fill-opacity="0.18"/>'
            f'<text class="shade" x="{xa + 3:.1f}" y="{by + 12:.1f}" font-size="{FONT - 2}" '
            f'fill="#8a5a00">{_esc(label)}</text>'
        )
    for v in yticks:
        y = float(py(v))
        out.append(
            f'<line x1="{bx:.1f}" y1="{y:.1f}" x2="{bx + bw:.1f}" y2="{y:.1f}" stroke="#ddd"/>'
            f'<text class="ytick" x="{bx - 6:.1f}" y="{y:.1f}" dy="0.35em" '
            f'text-anchor="end">{_fmt(v, ystep)}</text>'
        )
    for v in xt[1]:
        x = float(px(v))
        out.append(
            f'<line x1="{x:.1f}" y1="{by:.1f}" x2="{x:.1f}" y2="{by + bh:.1f}" stroke="#ddd"/>'
        )
        if last:
            out.append(
                f'<text class="xtick" x="{x:.1f}" y="{by + bh + 16:.1f}" '
                f'text-anchor="middle">{_fmt(v, xt[0])}</text>'
            )
    out.append(
        f'<rect x="{bx:.1f}" y="{by:.1f}" width="{bw:.1f}" height="{bh:.1f}" '
        'fill="none" stroke="#333"/>'
    )
    for k, (label, sx, sy) in enumerate(series):
        colour, dash = PALETTE[k % len(PALETTE)], DASHES[(k // len(PALETTE)) % len(DASHES)]
        style = f' stroke-dasharray="{dash}"' if dash else ""
        pts = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(px(sx), py(sy), strict=True))
        out.append(
            f'<polyline class="series" fill="none" stroke="{colour}" stroke-width="1.5"'
            f'{style} stroke-linejoin="round" points="{pts}"/>'
        )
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
    if last and p.get("xlabel"):
        out.append(
            f'<text x="{bx + bw / 2:.1f}" y="{by + bh + 36:.1f}" text-anchor="middle">'
            f"{_esc(p.get('xlabel', ''))}</text>"
        )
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
