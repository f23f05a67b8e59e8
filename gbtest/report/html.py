"""report.html: one self-contained file (inline CSS, SVG and a small script of its own; nothing
fetched, so it works offline) with the results table (sortable, filterable, linked to each
scenario's trace files, CAN log and rerun recording) and, per scenario, why it failed, every
check with its requirement, expected and measured values, the KPIs of each shift, and plots of
pressures, speeds, acceleration, jerk, gear and element modes: shift and fault windows shaded
apart, the emergency program's entry marked, each check's limit drawn on its signal and each
violation marked. The script zooms the time axis (drag, a KPI row's link, or ``#zoom=NAME:T0-T1``
in the address) and shows values under the pointer. Built from summary.json and the stored
traces, so ``gbtest report RUN`` can rebuild it at any time."""

from __future__ import annotations

import html
from collections.abc import Iterable
from pathlib import Path
from urllib.parse import quote

import numpy as np

from gbtest.can.dbc import GEAR_CODES, UNKNOWN_GEAR
from gbtest.paths import safe_name, write_atomic
from gbtest.report.entries import iter_summary
from gbtest.report.heatmap import SweepMaps
from gbtest.report.script import SCRIPT
from gbtest.report.svgplot import Panel, Series, Shade, subplots
from gbtest.schema import Entry
from gbtest.scoring.expectations import JERK, abs_jerk, signal_values
from gbtest.scoring.kpis import DEFINITIONS, UNITS
from gbtest.scoring.signals import SignalSets, recorded_sets, reference_sets
from gbtest.trace import load_trace
from gbtest.units import signal_unit

BAR, RPM = 1e5, 2.0 * np.pi / 60.0
CSS = """
body { font-family: sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; margin-bottom: 1.5em; }
th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #f0f0f0; }
.pass { background: #d9f2d9; } .fail { background: #f8d0d0; }
.xfail { background: #fdf0c8; } .error { background: #e8c8f0; }
section { margin-bottom: 2.5em; } svg { max-width: 100%; height: auto; }
.kpi td, .checks td { font-size: 90%; }
.checks caption { text-align: left; font-weight: bold; padding: 2px 0; }
.why { border-left: 5px solid #c00000; background: #fbe9e9; padding: 4px 12px; margin: 8px 0; }
.why.xfail { border-color: #d9a400; background: #fdf6dc; }
.why ul { margin: 4px 0; }
.results th { cursor: pointer; user-select: none; }
.results th.asc::after { content: " ▲"; } .results th.desc::after { content: " ▼"; }
.hint { color: #666; font-size: 90%; }
svg.plot rect.hit { cursor: crosshair; }
#tip { position: fixed; pointer-events: none; background: rgba(255,255,255,.95);
       border: 1px solid #888; padding: 3px 6px; font-size: 12px; white-space: pre; }
"""

# A sweep of more variants than this gets plots only for its variants that did not pass (and
# at most this many): a plot is ~400 kB of SVG, and the heat maps show the rest.
MAX_SWEEP_PLOTS = 24
# A run of more entries than this lists only those that did not pass, at most this many, in
# the results table and with sections of their own; the heat maps and counts cover the rest
# (and summary.json has every entry). 10,000 sections would be a page no browser opens.
MAX_LISTED = 500


class Survey:
    """What report.html decides from a first pass over the entries, keeping no more than
    the names it will draw and list: which entries get plots, which are listed."""

    def __init__(self) -> None:
        self.total = 0
        self._plain: set[str] = set()  # scenarios of no sweep: all plotted
        self._members: dict[str, int] = {}  # sweep -> its entries
        self._sweep_all: dict[str, list[str]] = {}  # its first MAX_SWEEP_PLOTS + 1 entries
        self._sweep_failed: dict[str, list[str]] = {}  # its first MAX_SWEEP_PLOTS not passed
        self._failed: list[str] = []  # the run's first MAX_LISTED not passed

    def add(self, e: Entry) -> None:
        self.total += 1
        name, sweep, passed = e["name"], e.get("sweep"), e["verdict"] == "pass"
        if not passed and len(self._failed) < MAX_LISTED:
            self._failed.append(name)
        if sweep is None:
            self._plain.add(name)
            return
        self._members[sweep] = self._members.get(sweep, 0) + 1
        first = self._sweep_all.setdefault(sweep, [])
        if len(first) <= MAX_SWEEP_PLOTS:
            first.append(name)
        failed = self._sweep_failed.setdefault(sweep, [])
        if not passed and len(failed) < MAX_SWEEP_PLOTS:
            failed.append(name)

    def plotted(self) -> set[str]:
        out = set(self._plain)
        for sweep, n in self._members.items():
            out |= set(
                self._sweep_all[sweep] if n <= MAX_SWEEP_PLOTS else self._sweep_failed[sweep]
            )
        return out

    def listed(self) -> set[str] | None:
        """The entries listed (None: all of them)."""
        return None if self.total <= MAX_LISTED else set(self._failed)


def plotted(entries: Iterable[Entry]) -> set[str]:
    """The entries that get plots in report.html (by name)."""
    survey = Survey()
    for e in entries:
        survey.add(e)
    return survey.plotted()


MARGIN_S = (0.3, 0.5)  # a shift's zoom: this long before its command and after its end
LANE = 5.0  # the mode lanes: an element's modes -1..2 at LANE * k + 0..3
MODE_LABELS = {-1: "backward", 0: "stuck", 1: "forward", 2: "free"}  # friction.MODE_NAMES
MODE_SHORT = {-1: "bwd", 0: "stuck", 1: "fwd", 2: "free"}


def _shades(shifts: list[Entry], faults: list[Entry]) -> list[Shade]:
    out: list[Shade] = []
    for s in shifts:
        out.append((s["t_command"], s["t_command"] + s["shift_s"], f"{s['frm']}-{s['to']}",
                    "shift"))  # fmt: skip
    for f in faults:
        end = f.get("end")
        out.append((f["start"], end if end is not None else float("inf"), f["fault"], "fault"))
    return out


def shift_zoom(s: Entry) -> tuple[float, float]:
    """The time range a KPI row's zoom link shows: the shift and a margin either side."""
    return s["t_command"] - MARGIN_S[0], s["t_command"] + s["shift_s"] + MARGIN_S[1]


def check_zoom(c: Entry) -> tuple[float, float] | None:
    """The time range a check's zoom link shows: its window (a whole-run one: around its
    worst value), or None."""
    w, t = c.get("window"), c.get("t")
    if w is not None and w[1] - w[0] <= 3.0:
        return w[0] - MARGIN_S[0], w[1] + MARGIN_S[1]
    if t is not None:
        return t - 0.5, t + 0.5
    return None


def _gear_ticks(trace: dict[str, np.ndarray]) -> list[tuple[float, str]]:
    """R, N, 1 .. the highest gear seen (5 at least): how gear/actual codes them."""
    g = trace.get("gear/actual", np.array([]))
    top = int(np.nanmax(g)) if np.isfinite(g).any() else 0
    return [(-1.0, "R"), (0.0, "N")] + [(float(k), str(k)) for k in range(1, max(5, top) + 1)]


def _target_as_actual(code: np.ndarray) -> np.ndarray:
    """egs/gear_target's CAN codes (R 14, unknown 15) on gear/actual's axis (R -1)."""
    code = np.asarray(code, dtype=float)
    out = np.where(code == GEAR_CODES["R"], -1.0, code)
    return np.where(code == UNKNOWN_GEAR, np.nan, out)


def scenario_plots(
    name: str,
    shifts: list[Entry],
    faults: list[Entry],
    trace: dict[str, np.ndarray],
    sets: SignalSets | None = None,
    checks: list[Entry] | None = None,
    emergency: float | None = None,
) -> str:
    """The SVG of one scenario's signals (``sets``: its gearbox's, default the reference's):
    shift and fault windows shaded apart, the emergency program's entry marked, each check's
    limit drawn on the plot of its signal (a jerk check's on the jerk, derived as the scoring
    derives it) and each failed check's violation marked where it happened."""
    sets = sets or reference_sets()
    t = trace["t"]
    if not len(t):
        return "<p>(no trace)</p>"
    checks = checks or []
    shades = _shades(shifts, faults)
    t_end = float(t[-1]) if len(t) else 0.0
    shades = [(sh[0], min(sh[1], t_end), *sh[2:]) for sh in shades]

    def have(names: tuple[str, ...]) -> list[str]:
        return [n for n in names if n in trace]

    panels: list[Panel] = []
    scale_of: dict[str, tuple[int, float]] = {}  # signal -> its panel and SI per plotted unit

    def add(panel: Panel, scale: float) -> None:
        for label, _, _ in panel["series"]:
            scale_of[label] = (len(panels), scale)
        panel["shade"] = list(shades)
        panels.append(panel)

    if have(sets.pressures):
        add({"series": [(n, t, trace[n] / BAR) for n in have(sets.pressures)],
             "ylabel": "pressure, bar"}, BAR)  # fmt: skip
    if have(sets.speeds):
        add({"series": [(n, t, trace[n] / RPM) for n in have(sets.speeds)],
             "ylabel": "speed, rpm"}, RPM)  # fmt: skip
    if "a/vehicle" in trace:
        add({"series": [("a/vehicle", t, trace["a/vehicle"])], "ylabel": "acceleration, m/s²",
             "height": 140}, 1.0)  # fmt: skip
        add({"series": [(JERK, t, abs_jerk(trace))], "ylabel": "|jerk|, m/s³",
             "height": 120}, 1.0)  # fmt: skip
    # a limit on a signal none of these panels has: a panel of its own
    for c in checks:
        sig = c.get("signal")
        if sig and sig not in scale_of and (c.get("lo") is not None or c.get("hi") is not None):
            y = signal_values(trace, sig)
            if y is not None:
                unit = c.get("unit") or signal_unit(sig)
                sc = float(c.get("scale") or 1.0)
                add({"series": [(sig, t, y / sc)], "ylabel": f"{sig}, {unit}" if unit else sig,
                     "height": 120}, sc)  # fmt: skip
    gears = [n for n in ("gear/actual", "egs/gear_target") if n in trace]
    if gears:
        series: list[Series] = [
            (n, t, trace[n] if n == "gear/actual" else _target_as_actual(trace[n])) for n in gears
        ]
        ticks = _gear_ticks(trace)
        add({"series": series, "ylabel": "gear", "height": 22 * len(ticks), "yticks": ticks,
             "names": [(0.0, {int(v): g for v, g in ticks})] * len(series)}, 1.0)  # fmt: skip
    modes = [f"mode/{e}" for e in sets.elements if f"mode/{e}" in trace]
    if modes:
        # one lane per element, its modes (-1 backward, 0 stuck, 1 forward, 2 free) within it
        series = [(m, t, trace[m] + 1.0 + LANE * k) for k, m in enumerate(modes)]
        ticks = [(LANE * k + m + 1.0, f"{el[5:]} {MODE_SHORT[m]}")
                 for k, el in enumerate(modes) for m in MODE_SHORT]  # fmt: skip
        add({"series": series, "ylabel": "", "title": "element modes, a lane each",
             "height": 48 * len(modes), "yticks": ticks, "tick_font": 9,
             "names": [(LANE * k + 1.0, MODE_LABELS) for k in range(len(modes))]}, 1.0)  # fmt: skip
    if not panels:
        return "<p>(no trace)</p>"
    panels[-1]["xlabel"] = "t, s"
    _overlay(panels, scale_of, checks, trace, emergency)
    focus = [shift_zoom(s) for s in shifts]
    focus += [z for c in checks if not c.get("passed") and (z := check_zoom(c)) is not None]
    return subplots(panels, name, width=1000, focus=focus, name=name)


def _shade(p: Panel, shade: Shade) -> None:
    p["shade"] = [*(p.get("shade") or []), shade]


def _overlay(
    panels: list[Panel],
    scale_of: dict[str, tuple[int, float]],
    checks: list[Entry],
    trace: dict[str, np.ndarray],
    emergency: float | None,
) -> None:
    """Limits, violations and the emergency program's entry, onto the panels."""
    t = trace["t"]
    if emergency is not None:
        for k, p in enumerate(panels):
            p.setdefault("vlines", []).append((emergency, "emergency" if k == 0 else "", "event"))
    for c in checks:
        sig = c.get("signal")
        if sig not in scale_of:
            if not c.get("passed") and c.get("t") is not None:  # a shift, a tie-up: when
                for p in panels:
                    p.setdefault("vlines", []).append((c["t"], "", "violation"))
            continue
        k, scale = scale_of[sig]
        p = panels[k]
        w = c.get("window") or (float(t[0]), float(t[-1]))
        u = f" {c['unit']}" if c.get("unit") else ""
        cs = float(c.get("scale") or 1.0)
        for key, word in (("lo", "min"), ("hi", "max")):
            if c.get(key) is not None:
                label = f"{word} {c[key] / cs:g}{u}" + (
                    f" ({c['requirement']})" if c.get("requirement") else ""
                )
                p.setdefault("limits", []).append((c[key] / scale, w[0], w[1], label))
        if c.get("passed"):
            continue
        if c.get("lo") is None and c.get("hi") is None:  # an event: where it was expected
            _shade(p, (w[0], w[1], f"expected: {c['name']}", "window"))
            if c.get("t") is not None:
                p.setdefault("vlines", []).append((c["t"], "", "violation"))
            continue
        y = signal_values(trace, sig)
        if y is None:
            continue
        inside = (t >= w[0]) & (t <= w[1])
        bad = inside & (((y > c["hi"]) if c.get("hi") is not None else False)
                        | ((y < c["lo"]) if c.get("lo") is not None else False))  # fmt: skip
        edges = np.flatnonzero(np.diff(np.r_[0, bad.astype(int), 0]))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            _shade(p, (float(t[a]), float(t[b - 1]), "", "violation"))
        when = c.get("t")
        if when is None and bad.any():  # a KPI's: the worst sample in its window
            dev = np.where(bad, np.abs(y - (c["hi"] if c.get("hi") is not None else c["lo"])), -1)
            when = float(t[int(np.argmax(dev))])
        if when is not None:
            i = min(int(np.searchsorted(t, when)), len(t) - 1)
            said = f"{c['name']}: {c.get('measured', '')}"
            p.setdefault("markers", []).append((when, float(y[i]) / scale, said))
            p.setdefault("vlines", []).append((when, "", "violation"))


def _rounded(value: float) -> str:
    """A KPI to the digits that mean something: three, and a round-off residue as 0 (a
    flare of 2.9e-11 rpm is none)."""
    return "0" if abs(value) < 1e-6 else f"{value:.3g}"


def _run_line(doc: Entry) -> str:
    """Who ran what, where and with which versions: summary.json's ``run``."""
    run = doc.get("run")
    if not run:
        return ""
    commit = f" (git {run['git_commit']})" if run.get("git_commit") else ""
    libs = ", ".join(f"{k} {v}" for k, v in run.get("libraries", {}).items() if v)
    return (
        f"<p>{html.escape(str(run.get('started', '')))} on {html.escape(str(run.get('host', '')))}"
        f": <code>{html.escape(str(run.get('command', '')))}</code>; gbtest "
        f"{html.escape(str(run.get('gbtest', '')))}{html.escape(commit)}, Python "
        f"{html.escape(str(run.get('python', '')))}; {html.escape(libs)}</p>"
    )


def _zoom_link(name: str, span: tuple[float, float] | None, text: str = "zoom") -> str:
    """A link that zooms the scenario's plots to a time range (``#zoom=NAME:T0-T1``, which
    the page's script honours on load too)."""
    if span is None:
        return ""
    frag = f"zoom={quote(name, safe='')}:{span[0]:.3f}-{span[1]:.3f}"
    return f'<a class="zoom" href="#{html.escape(frag)}">{html.escape(text)}</a>'


def _kpi_table(entry: Entry, linked: bool = True) -> str:
    shifts = entry.get("shifts", [])
    if not shifts:
        return ""
    cols = ("t_command", "shift_s", "reaction_s", "slip_s", "peak_jerk", "accel_p2p",
            "torque_hole", "lockup_overshoot", "flare_rpm", "tie_up_s", "excess_tie_up_s",
            "lockin_jerk")  # fmt: skip
    head = "".join(f"<th>{html.escape(c)}{_unit(c)}</th>"
                   for c in ("shift", "kind", *cols, "peak bar", "slip energy J"))  # fmt: skip
    rows = []
    for s in shifts:
        cells = [f"{s['frm']}→{s['to']}", str(s.get("kind", ""))]
        cells += ["–" if s.get(c) is None else _rounded(s[c]) for c in cols]
        cells.append(", ".join(f"{k} {v:.3g}" for k, v in s.get("oncoming_peak_bar", {}).items()))
        cells.append(", ".join(f"{k} {v:.4g}" for k, v in s.get("slip_energy_j", {}).items()))
        tds = [f"<td>{html.escape(c)}</td>" for c in cells]
        if linked:
            tds[0] = f"<td>{html.escape(cells[0])} {_zoom_link(entry['name'], shift_zoom(s))}</td>"
        rows.append("<tr>" + "".join(tds) + "</tr>")
    return f'<table class="kpi"><tr>{head}</tr>{"".join(rows)}</table>'


def _unit(kpi: str) -> str:
    return f", {UNITS[kpi]}" if kpi in UNITS else ""


def _why(entry: Entry) -> str:
    """Why the scenario did not pass: its failure reasons, each linked to where it happened."""
    if entry["verdict"] == "pass" or not entry.get("failures"):
        return ""
    zooms = {f: check_zoom(c) for c in entry.get("checks", []) for f in c.get("failures", [])}
    items = "".join(
        f"<li>{html.escape(f)} {_zoom_link(entry['name'], zooms.get(f), 'show')}</li>"
        for f in entry["failures"]
    )
    what = {"xfail": "Failed as expected", "error": "Error"}.get(entry["verdict"], "Failed")
    why = f" ({html.escape(entry['xfail'])})" if entry.get("xfail") else ""
    return f'<div class="why {entry["verdict"]}"><b>{what}{why}, because:</b><ul>{items}</ul></div>'


def _checks_table(entry: Entry, linked: bool = True) -> str:
    """Every check of the scenario, passed ones too: requirement, expected, measured."""
    checks = entry.get("checks", [])
    if not checks:
        return ""
    rows = []
    for c in checks:
        v = "pass" if c.get("passed") else "fail"
        link = _zoom_link(entry["name"], check_zoom(c)) if linked else ""
        rows.append(
            f'<tr class="{v}"><td>{html.escape(c.get("requirement") or "")}</td>'
            f"<td>{html.escape(c['name'])}</td><td>{html.escape(c.get('expected', ''))}</td>"
            f"<td>{html.escape(c.get('measured', ''))}</td><td>{v}</td><td>{link}</td></tr>"
        )
    passed = sum(1 for c in checks if c.get("passed"))
    return (
        f'<table class="checks"><caption>Checks: {passed} of {len(checks)} passed</caption>'
        "<tr><th>requirement</th><th>check</th><th>expected</th><th>measured</th>"
        f"<th>result</th><th></th></tr>{''.join(rows)}</table>"
    )


def _files(entry: Entry, run_dir: Path) -> str:
    """Links to the scenario's trace files, CAN log and rerun recording, where they exist."""
    links: list[tuple[str, str]] = []
    traces = entry.get("trace_files") or ({"npz": entry["trace"]} if entry.get("trace") else {})
    links += [(f"trace ({fmt.upper()})", path) for fmt, path in traces.items()]
    links += [(f"CAN log ({fmt.upper()})", path)
              for fmt, path in (entry.get("can_log") or {}).items()]  # fmt: skip
    rrd = Path("rerun") / f"{safe_name(entry['name'])}.rrd"
    if (run_dir / rrd).is_file():
        links.append(("rerun recording", str(rrd)))
    return " · ".join(
        f'<a class="file" href="{html.escape(quote(p))}">{html.escape(label)}</a>'
        for label, p in links
        if (run_dir / p).is_file()
    )


def _load_effect_table(entry: Entry) -> str:
    sags = entry.get("load_effect", [])
    if not sags:
        return ""
    rows = "".join(
        f"<tr><td>{html.escape(s['filling'])}</td><td>{s['window'][0]:.3f}–{s['window'][1]:.3f}"
        f"</td><td>{html.escape(s['signal'])}</td><td>{s['depth'] / BAR:.2f}</td>"
        f"<td>{s['t_min']:.3f}</td><td>{s['shortfall'] / BAR:.2f}</td></tr>"
        for s in sags
    )
    return (
        "<p>Load effect: pressures that fell below their set point while an element filled"
        "</p><table><tr><th>filling</th><th>fill s</th><th>signal</th><th>sag bar</th>"
        f"<th>deepest at s</th><th>below set bar</th></tr>{rows}</table>"
    )


def _against_table(entry: Entry) -> str:
    a = entry.get("against")
    if not a:
        return ""
    rows = "".join(
        f"<tr><td>{html.escape(name)}</td><td>{d['rms']:.3g}</td><td>{d['max']:.3g}</td>"
        f"<td>{d['t_max']:.3f}</td><td>{'ok' if d['tube_ok'] else 'violated'}</td>"
        f"<td>{html.escape(d['unit'])}</td></tr>"
        for name, d in a["signals"].items()
    )
    note = "" if a.get("parameters_match") else " (built with other parameters)"
    model = html.escape(str(a.get("golden_model", "acausal")))
    return (
        f"<p>Against the golden trace of the {model} model{note}: tube ±{a['p_tol_bar']:g} bar, "
        f"±{a['time_tol_s']:g} s</p><table><tr><th>signal</th><th>rms</th><th>max</th>"
        f"<th>t_max s</th><th>tube</th><th>unit</th></tr>{rows}</table>"
    )


def _result_row(e: Entry, run_dir: Path) -> str:
    v = e["verdict"]
    em = e.get("emergency")
    notes = "; ".join(e.get("failures", []))
    checks = e.get("checks", [])
    passed = sum(1 for c in checks if c.get("passed"))
    reqs = ", ".join(sorted({c["requirement"] for c in checks if c.get("requirement")}))
    return (
        f'<tr class="{v}"><td><a href="#{html.escape(e["name"])}">{html.escape(e["name"])}'
        f"</a></td><td>{v}</td><td>{f'{passed}/{len(checks)}' if checks else ''}</td>"
        f"<td>{html.escape(reqs)}</td>"
        f"<td>{html.escape(' '.join(e.get('gear_sequence', [])))}</td>"
        f"<td>{'' if em is None else f'{em:.2f} s'}</td><td>{_files(e, run_dir)}</td>"
        f"<td>{html.escape(notes)}</td></tr>"
    )


def _results_table(rows: list[str], left_out: int = 0) -> str:
    head = "".join(f"<th>{h}</th>" for h in ("scenario", "verdict", "checks passed",
                   "requirements", "gears", "emergency", "files", "notes"))  # fmt: skip
    note = (
        f'<p class="hint">{left_out} more scenarios are not listed here (of a run this large '
        f"only those that did not pass are, at most {MAX_LISTED}): the counts and heat maps "
        "above include them, summary.json and results.jsonl have every entry.</p>"
        if left_out
        else ""
    )
    return (
        '<p class="tools"><input type="search" id="filter" placeholder="filter scenarios '
        '(name, verdict, requirement, reason)" size="50"> <span class="hint">click a column '
        "header to sort</span></p>"
        f'<table class="results"><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}'
        f"</tbody></table>{note}"
    )


def _section(e: Entry, run_dir: Path, plots: dict[str, str] | None, drawn: bool) -> str:
    """One scenario's section: why it failed, its checks, KPIs, files and plots."""
    body = (plots or {}).get(e["name"], "") if drawn else ""
    if not body and e.get("trace") and drawn and (run_dir / e["trace"]).is_file():
        trace = load_trace(run_dir / e["trace"])
        sets = recorded_sets(e)
        body = scenario_plots(e["name"], e.get("shifts", []), e.get("faults", []), trace,
                              sets, e.get("checks", []), e.get("emergency"))  # fmt: skip
    faults = ", ".join(f"{f['fault']} on {f['target']} from {f['start']:g} s"
                       for f in e.get("faults", []))  # fmt: skip
    faults = f" — faults: {faults}" if faults else ""
    files = _files(e, run_dir)
    plotted_here = bool(body) and "<svg" in body
    hint = ('<p class="hint">Drag across a plot to zoom its time axis, double-click to '
            "zoom out; hover for values.</p>" if plotted_here else "")  # fmt: skip
    return (
        f'<section id="{html.escape(e["name"])}"><h2>{html.escape(e["name"])} '
        f'<span class="{e["verdict"]}">{e["verdict"]}</span></h2>'
        f"<p>{html.escape(e.get('file', '') + faults)}"
        f"{' — ' + files if files else ''}</p>{_why(e)}"
        f"{_checks_table(e, plotted_here)}{_kpi_table(e, plotted_here)}"
        f"{_load_effect_table(e)}{_against_table(e)}{hint}{body}</section>"
    )


def build_html(run_dir: Path, plots: dict[str, str] | None = None) -> Path:
    """Write report.html into the run folder from its summary.json and traces (or the plots
    already drawn, by scenario). The entries are read twice, one at a time (what to draw and
    list, then the page), so a run of any size is never held whole; a run of more than
    MAX_LISTED entries lists only those that did not pass (``Survey``)."""
    summary = run_dir / "summary.json"
    doc, entries = iter_summary(summary)
    survey = Survey()
    maps = SweepMaps(doc.get("sweeps", {}))
    for e in entries:
        survey.add(e)
        maps.add(e)
    drawn, listed = survey.plotted(), survey.listed()
    counts = ", ".join(f"{n} {v}" for v, n in doc.get("counts", {}).items())
    sections, rows = [], []
    for e in iter_summary(summary)[1]:
        if listed is not None and e["name"] not in listed:
            continue
        rows.append(_result_row(e, run_dir))
        sections.append(_section(e, run_dir, plots, e["name"] in drawn))
    left_out = survey.total - len(rows)

    defs = "".join(
        f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>"
        for k, v in doc.get("kpi_definitions", DEFINITIONS).items()
    )
    page = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>gbtest report {html.escape(run_dir.name)}</title><style>{CSS}</style></head>"
        f"<body><h1>gbtest report {html.escape(run_dir.name)}</h1>{_run_line(doc)}"
        f"<p>{html.escape(counts)}</p>"
        f"{maps.html()}{_results_table(rows, left_out)}{''.join(sections)}"
        f'<h2>KPI definitions</h2><dl>{defs}</dl><div id="tip" hidden></div>'
        f"<script>{SCRIPT}</script></body></html>\n"
    )
    out = run_dir / "report.html"
    write_atomic(out, page)
    return out
