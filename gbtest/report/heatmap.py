"""Heat maps of a sweep for report.html: one axis along the rows, the other axes crossed
along the columns, each cell a variant's verdict or a value (a shift KPI, the emergency
entry). Self-contained SVG like the plots; a cell's tooltip (``<title>``) names its variant
and id, so a result can be found again and rerun with ``--variant ID``."""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from gbtest.report.svgplot import CHAR_W, FONT, _esc
from gbtest.schema import Entry
from gbtest.scoring.expectations import JERK
from gbtest.scoring.kpis import UNITS
from gbtest.units import BAR

VERDICT_COLOURS = {"pass": "#4daf4a", "fail": "#e41a1c", "xfail": "#ffbf00", "error": "#984ea3"}
EMPTY = "#eeeeee"  # no such variant in the run (filtered out, not run yet)
# a sequential scale, light to dark (the ends of matplotlib's viridis, reversed)
SCALE = ("#fde725", "#7ad151", "#22a884", "#2a788e", "#414487", "#440154")
CELL_W, CELL_H, PAD = 64, 22, 8
SCALE_H = 16  # px, one step of the value scale
# A heat map's columns at most: the column axes past them are folded into the cells, each
# cell then the variants of all their values (a grid of 10,000 variants stays a map to read,
# and its cells stay as few as this times the rows however many variants there are).
MAX_COLUMNS = 40
# a folded verdict cell's colour by its share of passes, none to all
SHARE = ("#e41a1c", "#f46d43", "#fdae61", "#a6d96a", "#4daf4a")


# A cell's value as its summary entry holds it (an Entry's, so Any: a verdict, a number, or
# None where the entry has no value), or ... where no variant ran
Cell = Any


@dataclass
class HeatmapData:
    sweep: str
    value: str
    rows_axis: str
    col_axes: list[str]
    rows: list[object]  # the row axis's values
    cols: list[tuple[object, ...]]  # the column axes' values, crossed
    cells: list[list[Cell]]  # [row][col]
    names: list[list[str]]  # [row][col]: the variant's name ("": no variant)
    ids: list[list[str]]  # [row][col]: its id
    # [row][col]: is the value beyond the limit its variant was checked against (None: no
    # such limit); the limit contour goes around the cells beyond it
    beyond: list[list[bool | None]] = field(default_factory=list)
    limits: list[str] = field(default_factory=list)  # the limits, as the key says them
    # the column axes folded into the cells (MAX_COLUMNS): each cell then holds every
    # variant of their values, a verdict cell its passes of them (``passed``), a value cell
    # the largest value (its variant named) and beyond where any is
    folded: list[str] = field(default_factory=list)
    counts: list[list[int]] = field(default_factory=list)  # [row][col]: variants in the cell
    passed: list[list[int]] = field(default_factory=list)  # [row][col]: of them passed


def cell_value(entry: Entry, value: str) -> Cell:
    """A summary entry's value for a heat map: its verdict, its emergency-program entry (s,
    None: never), its wall time, or a KPI of its first FROM-TO shift (None: no such shift)."""
    if value in ("verdict", "emergency", "wall_s"):
        return entry.get(value)
    shift, _, path = value.partition(".")
    frm, _, to = shift.partition("-")
    for s in entry.get("shifts", []):
        if s.get("frm") == frm and s.get("to") == to:
            v: object = s
            for part in path.split("."):
                v = v.get(part) if isinstance(v, dict) else None
            return v
    return None


PER_ELEMENT_UNITS = {"oncoming_peak_bar": "bar", "slip_energy_j": "J", "peak_slip_power_w": "W"}


def value_unit(value: str) -> str:
    """The unit of a heat map's value: s for the emergency entry and the wall time, a KPI's
    own (``kpis.UNITS``), bar, J or W for the per-element ones; "" for the verdict."""
    if value in ("emergency", "wall_s"):
        return "s"
    _, _, path = value.partition(".")
    kpi, _, _ = path.partition(".")
    return PER_ELEMENT_UNITS.get(kpi) or UNITS.get(kpi, "")


def cell_limit(entry: Entry, value: str) -> tuple[bool, str] | None:
    """Is the entry's value beyond the limit it was checked against, and that limit in words
    (from the entry's checks: a shift KPI's limit, a limit on the element's pressure, the
    emergency program's window); None where it was checked against none."""
    checks = entry.get("checks") or []
    v = cell_value(entry, value)
    if value == "emergency":
        c = next((c for c in checks if c.get("name") == "emergency"), None)
        return None if c is None else (not c.get("passed"), f"emergency: {c['expected']}")
    shift, _, path = value.partition(".")
    frm, _, to = shift.partition("-")
    kpi, _, element = path.partition(".")
    if not _finite(v):
        return None
    if kpi == "oncoming_peak_bar":
        c = next((c for c in checks if c.get("signal") == f"p/{element}"
                  and (c.get("lo") is not None or c.get("hi") is not None)), None)  # fmt: skip
        scale = BAR
        text = f"{c['name']}: {c['expected']}" if c else ""
    else:
        head = f"shift {frm}->{to} at "
        c = next((c for c in checks if c.get("name", "").startswith(head)
                  and f": {kpi} (" in c.get("name", "")), None)  # fmt: skip
        text = f"{kpi} of {frm}->{to}: {c['expected']}" if c else ""
        if c is None and kpi == "peak_jerk":  # else the scenario's own jerk limit
            c = next((c for c in checks if c.get("signal") == JERK and c.get("hi")), None)
            text = f"{c['name']}: {c['expected']}" if c else ""
        scale = 1.0
    if c is None:
        return None
    lo, hi = c.get("lo"), c.get("hi")
    over = hi is not None and float(v) > hi / scale
    under = lo is not None and float(v) < lo / scale
    return over or under, text


def _key(v: object) -> str:
    return json.dumps(v, sort_keys=True)


def heatmap_data(
    entries: Iterable[Entry], sweep: str, layout: Entry, heatmap: dict[str, str]
) -> HeatmapData:
    """The cells of one heat map of a sweep, from the run's summary entries."""
    maker = HeatmapMaker(sweep, layout, heatmap)
    for e in entries:
        maker.add(e)
    return maker.data()


@dataclass
class _Cell:
    """What a heat map keeps of the variants in one cell (one, unless axes are folded)."""

    value: Cell = ...
    name: str = ""
    id: str = ""
    beyond: bool | None = None
    limits: list[str] = field(default_factory=list)
    n: int = 0
    passed: int = 0
    worst: str = "pass"  # the worst verdict among them


WORSE = ("pass", "xfail", "fail", "error")


class HeatmapMaker:
    """One heat map, fed a run's entries one at a time: it keeps one small record per cell
    (rows x at most MAX_COLUMNS columns), never the entries."""

    def __init__(self, sweep: str, layout: Entry, heatmap: dict[str, str]) -> None:
        self.sweep, self.value, self.rows_axis = sweep, heatmap["value"], heatmap["rows"]
        self.axes: dict[str, list[object]] = layout["axes"]
        crossed = [a for a in self.axes if a != self.rows_axis and len(self.axes[a]) > 1]
        self.col_axes: list[str] = []
        for a in crossed:
            if self.col_axes and math.prod(len(self.axes[c]) for c in [*self.col_axes, a]) > (
                MAX_COLUMNS
            ):
                break
            self.col_axes.append(a)
        self.folded = crossed[len(self.col_axes) :]
        self.cells: dict[tuple[str, tuple[str, ...]], _Cell] = {}

    def add(self, e: Entry) -> None:
        if e.get("sweep") != self.sweep:
            return
        var = e.get("variant", {})
        key = (_key(var.get(self.rows_axis)), tuple(_key(var.get(a)) for a in self.col_axes))
        v = cell_value(e, self.value)
        got = None if self.value == "verdict" else cell_limit(e, self.value)
        if not self.folded:  # one variant a cell: the later of two stands
            self.cells[key] = _Cell(v, e["name"], e.get("id", ""),
                                    None if got is None else got[0],
                                    [] if got is None else [got[1]])  # fmt: skip
            return
        c = self.cells.setdefault(key, _Cell())
        c.n += 1
        verdict = str(e.get("verdict"))
        c.passed += verdict == "pass"
        if verdict in WORSE and WORSE.index(verdict) > WORSE.index(c.worst):
            c.worst = verdict
        if got is not None:
            c.beyond = bool(c.beyond) or got[0]
            if got[1] not in c.limits:
                c.limits.append(got[1])
        if self.value == "verdict":
            if c.name == "" or (verdict == c.worst and c.value != c.worst):
                c.value, c.name, c.id = verdict, e["name"], e.get("id", "")
        elif c.name == "" or (_finite(v) and (not _finite(c.value) or float(v) > c.value)):
            c.value, c.name, c.id = v, e["name"], e.get("id", "")

    def data(self) -> HeatmapData:
        rows = list(self.axes.get(self.rows_axis, []))
        cols = list(itertools.product(*(self.axes[a] for a in self.col_axes)))
        d = HeatmapData(self.sweep, self.value, self.rows_axis, self.col_axes, rows, cols,
                        [], [], [], [], [], list(self.folded))  # fmt: skip
        for r in rows:
            hits = [self.cells.get((_key(r), tuple(_key(v) for v in c))) for c in cols]
            d.cells.append([... if h is None else h.value for h in hits])
            d.names.append(["" if h is None else h.name for h in hits])
            d.ids.append(["" if h is None else h.id for h in hits])
            d.beyond.append([None if h is None else h.beyond for h in hits])
            d.counts.append([0 if h is None else max(h.n, 1) for h in hits])
            d.passed.append([0 if h is None else h.passed for h in hits])
            for h in hits:
                for text in h.limits if h is not None else []:
                    if text not in d.limits:
                        d.limits.append(text)
        return d


def _label(axis: str, v: object) -> str:
    return str(v) if axis in ("scenario", "fault") else f"{axis.split('.')[-1]}={v}"


def _colour(v: Cell, lo: float, hi: float) -> str:
    if v is ... or v is None:
        return EMPTY
    if isinstance(v, str):
        return VERDICT_COLOURS.get(v, EMPTY)
    x = 0.0 if hi <= lo else (float(v) - lo) / (hi - lo)
    return SCALE[min(len(SCALE) - 1, int(x * len(SCALE)))]


def _share(n: int, passed: int, worst: str) -> str:
    """A folded verdict cell's colour: green all passed, the worst verdict's none did, else
    by the share that did."""
    if passed == n:
        return SHARE[-1]
    if passed == 0:
        return VERDICT_COLOURS.get(worst, EMPTY)
    return SHARE[min(len(SHARE) - 2, int(passed / n * (len(SHARE) - 1)))]


def _finite(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _text(v: Cell) -> str:
    if v is ...:
        return ""
    if v is None:
        return "–"
    if isinstance(v, str):
        return v
    return f"{float(v):.3g}"


def heatmap_svg(d: HeatmapData) -> str:
    """The heat map as SVG: row labels left, column labels slanted on top, a value scale."""
    numbers = [float(v) for row in d.cells for v in row if _finite(v)]
    u = value_unit(d.value)
    unit = f", {u}" if u else ""
    lo, hi = (min(numbers), max(numbers)) if numbers else (0.0, 1.0)
    row_labels = [_label(d.rows_axis, r) for r in d.rows]
    col_labels = [" · ".join(_label(a, v) for a, v in zip(d.col_axes, c, strict=True))
                  for c in d.cols]  # fmt: skip
    left = PAD + CHAR_W * max([len(s) for s in row_labels] + [len(d.rows_axis)]) + PAD
    head = PAD + 0.72 * CHAR_W * max([len(s) for s in col_labels] + [1]) + 30
    head += 16 if d.folded else 0  # the line naming the folded axes
    width = int(left + CELL_W * max(1, len(d.cols)) + 200)
    # tall enough for the value scale beside one or two rows too
    height = int(head + max(CELL_H * len(d.rows), SCALE_H * len(SCALE)) + 3 * PAD + 20
                 + (18 * len(d.limits) if d.limits else 0))  # fmt: skip
    out = [
        f'<svg class="heatmap" xmlns="http://www.w3.org/2000/svg" width="{width}" '
        f'height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif" '
        f'font-size="{FONT - 1}">',
        f'<rect width="{width}" height="{height}" fill="white"/>',
        f'<text x="{PAD}" y="18" font-size="{FONT + 2}" font-weight="bold">'
        f"{_esc(f'{d.sweep}: {d.value}{unit} by {d.rows_axis}')}</text>",
    ]
    if d.folded:
        each = "passed of its variants" if d.value == "verdict" else "the largest of its variants"
        out.append(f'<text class="folded" x="{PAD}" y="34">{_esc(f"each cell: {each}, over ")}'
                   f"{_esc(', '.join(d.folded))}</text>")  # fmt: skip
    for j, label in enumerate(col_labels):
        x, y = left + CELL_W * (j + 0.5), head - 6
        out.append(f'<text class="col" x="{x:.1f}" y="{y:.1f}" transform="rotate(-45 {x:.1f} '
                   f'{y:.1f})">{_esc(label)}</text>')  # fmt: skip
    for i, (label, row) in enumerate(zip(row_labels, d.cells, strict=True)):
        y = head + CELL_H * i
        out.append(f'<text class="row" x="{left - PAD:.1f}" y="{y + CELL_H / 2:.1f}" '
                   f'dy="0.35em" text-anchor="end">{_esc(label)}</text>')  # fmt: skip
        for j, v in enumerate(row):
            x = left + CELL_W * j
            fill = _colour(v, lo, hi)
            name = d.names[i][j]
            tip = f"{name} (id {d.ids[i][j]}): {_text(v)}" if name else "not run"
            if d.folded and name:
                n, ok = d.counts[i][j], d.passed[i][j]
                if d.value == "verdict":
                    fill = _share(n, ok, str(v))
                    tip = f"{ok} of {n} variants passed; the worst: {tip}"
                    v = f"{ok}/{n}"
                else:
                    tip = f"the largest of {n} variants ({ok} passed): {tip}"
            ink = "white" if fill in SCALE[3:] or fill in ("#e41a1c", "#984ea3") else "#222"
            cell = (
                f'<g class="cell"><title>{_esc(tip)}</title><rect x="{x:.1f}" y="{y:.1f}" '
                f'width="{CELL_W - 1}" height="{CELL_H - 1}" fill="{fill}"/><text '
                f'x="{x + CELL_W / 2:.1f}" y="{y + CELL_H / 2:.1f}" dy="0.35em" '
                f'text-anchor="middle" fill="{ink}">{_esc(_text(v))}</text></g>'
            )
            # a cell links to its variant's section of the report
            out.append(f'<a href="#{_esc(name)}">{cell}</a>' if name else cell)
    if numbers:
        out += _scale_bar(left + CELL_W * max(1, len(d.cols)) + 20, head, lo, hi, u)
    if d.limits:
        out += _contour(d.beyond, left, head)
        y = head + max(CELL_H * len(d.rows), SCALE_H * len(SCALE)) + 2 * PAD + 10
        for k, text in enumerate(d.limits):
            out.append(f'<line x1="{PAD}" y1="{y + 18 * k - 4:.1f}" x2="{PAD + 20}" '
                       f'y2="{y + 18 * k - 4:.1f}" stroke="{CONTOUR}" stroke-width="3"/>'
                       f'<text class="limit" x="{PAD + 26}" y="{y + 18 * k:.1f}">'
                       f"{_esc(text)} — the cells beyond it outlined</text>")  # fmt: skip
    out.append("</svg>")
    return "\n".join(out) + "\n"


CONTOUR = "#d62728"


def _contour(beyond: list[list[bool | None]], left: float, head: float) -> list[str]:
    """The limit as a contour: the edges between a cell beyond it and one that is not (or
    the map's edge), one path."""
    rows, cols = len(beyond), len(beyond[0]) if beyond else 0

    def bad(i: int, j: int) -> bool:
        return 0 <= i < rows and 0 <= j < cols and bool(beyond[i][j])

    segs = []
    for i in range(rows):
        for j in range(cols):
            if not bad(i, j):
                continue
            x0, y0 = left + CELL_W * j - 0.5, head + CELL_H * i - 0.5
            x1, y1 = x0 + CELL_W, y0 + CELL_H
            if not bad(i - 1, j):
                segs.append(f"M{x0:.1f},{y0:.1f}H{x1:.1f}")
            if not bad(i + 1, j):
                segs.append(f"M{x0:.1f},{y1:.1f}H{x1:.1f}")
            if not bad(i, j - 1):
                segs.append(f"M{x0:.1f},{y0:.1f}V{y1:.1f}")
            if not bad(i, j + 1):
                segs.append(f"M{x1:.1f},{y0:.1f}V{y1:.1f}")
    if not segs:
        return []
    return [f'<path class="contour" d="{"".join(segs)}" fill="none" stroke="{CONTOUR}" '
            'stroke-width="3" stroke-linecap="square"/>']  # fmt: skip


def _scale_bar(x: float, y: float, lo: float, hi: float, unit: str = "") -> list[str]:
    u = f" {unit}" if unit else ""
    out = []
    for k, colour in enumerate(reversed(SCALE)):
        out.append(f'<rect x="{x:.1f}" y="{y + SCALE_H * k:.1f}" width="{SCALE_H}" '
                   f'height="{SCALE_H}" fill="{colour}"/>')  # fmt: skip
    out.append(f'<text x="{x + 22:.1f}" y="{y + 12:.1f}">{_esc(_text(hi) + u)}</text>')
    out.append(f'<text x="{x + 22:.1f}" y="{y + SCALE_H * len(SCALE) - 4:.1f}">'
               f"{_esc(_text(lo) + u)}</text>")  # fmt: skip
    return out


class SweepMaps:
    """Every sweep of a run with its heat maps, fed the run's entries one at a time."""

    def __init__(self, sweeps: dict[str, Entry]) -> None:
        self.sweeps = sweeps
        self.counts: dict[str, dict[str, int]] = {name: {} for name in sweeps}
        self.makers = {name: [HeatmapMaker(name, layout, h) for h in layout.get("heatmaps", [])]
                       for name, layout in sweeps.items()}  # fmt: skip

    def add(self, e: Entry) -> None:
        name = e.get("sweep")
        if name not in self.counts:
            return
        counts = self.counts[name]
        counts[e["verdict"]] = counts.get(e["verdict"], 0) + 1
        for maker in self.makers[name]:
            maker.add(e)

    def html(self) -> str:
        parts = []
        for name, layout in self.sweeps.items():
            counts = self.counts[name]
            if not counts:
                continue
            summary = ", ".join(f"{n} {v}" for v, n in counts.items())
            maps = "".join(heatmap_svg(m.data()) for m in self.makers[name])
            parts.append(
                f'<section class="sweep"><h2>Sweep {_esc(name)}</h2><p>'
                f"{_esc(layout.get('file', ''))} — {_esc(layout.get('description', ''))} — "
                f"{sum(counts.values())} variants: {_esc(summary)}</p>{maps}</section>"
            )
        return "".join(parts)


def sweep_sections(doc: Entry) -> str:
    """Every sweep of a run summary with its heat maps, as HTML."""
    maps = SweepMaps(doc.get("sweeps", {}))
    for e in doc.get("scenarios", []):
        maps.add(e)
    return maps.html()
