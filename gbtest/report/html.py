"""report.html: one self-contained file (inline CSS and SVG, no scripts, nothing fetched) with
the results table and, per scenario, plots of pressures, speeds, acceleration, gear and element
modes, with the shift windows and the fault windows shaded. Built from summary.json and the
stored traces, so ``gbtest report RUN`` can rebuild it at any time."""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from gbtest.paths import write_atomic
from gbtest.report.heatmap import sweep_sections
from gbtest.report.svgplot import Panel, Shade, subplots
from gbtest.schema import Entry
from gbtest.scoring.kpis import DEFINITIONS
from gbtest.scoring.signals import SignalSets, recorded_sets, reference_sets
from gbtest.trace import load_trace

BAR, RPM = 1e5, 2.0 * np.pi / 60.0
CSS = """
body { font-family: sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; margin-bottom: 1.5em; }
th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #f0f0f0; }
.pass { background: #d9f2d9; } .fail { background: #f8d0d0; }
.xfail { background: #fdf0c8; } .error { background: #e8c8f0; }
section { margin-bottom: 2.5em; } svg { max-width: 100%; height: auto; }
.kpi td { font-size: 90%; }
"""
# A sweep of more variants than this gets plots only for its variants that did not pass (and
# at most this many): a plot is ~400 kB of SVG, and the heat maps show the rest.
MAX_SWEEP_PLOTS = 24


def plotted(entries: list[Entry]) -> set[str]:
    """The entries that get plots in report.html (by name)."""
    by_sweep: dict[str | None, list[Entry]] = {}
    for e in entries:
        by_sweep.setdefault(e.get("sweep"), []).append(e)
    out = set()
    for sweep, members in by_sweep.items():
        if sweep is None or len(members) <= MAX_SWEEP_PLOTS:
            out |= {e["name"] for e in members}
        else:
            failed = [e["name"] for e in members if e["verdict"] != "pass"]
            out |= set(failed[:MAX_SWEEP_PLOTS])
    return out


def _shades(shifts: list[Entry], faults: list[Entry]) -> list[Shade]:
    out: list[Shade] = []
    for s in shifts:
        out.append((s["t_command"], s["t_command"] + s["shift_s"], f"{s['frm']}-{s['to']}"))
    for f in faults:
        end = f.get("end")
        out.append((f["start"], end if end is not None else float("inf"), f["fault"]))
    return out


def scenario_plots(
    name: str,
    shifts: list[Entry],
    faults: list[Entry],
    trace: dict[str, np.ndarray],
    sets: SignalSets | None = None,
) -> str:
    """The SVG of one scenario's signals (``sets``: its gearbox's, default the reference's),
    shift and fault windows shaded."""
    sets = sets or reference_sets()
    t = trace["t"]
    if not len(t):
        return "<p>(no trace)</p>"
    shades = _shades(shifts, faults)
    t_end = float(t[-1]) if len(t) else 0.0
    shades = [(a, min(b, t_end), label) for a, b, label in shades]

    def have(names: tuple[str, ...]) -> list[str]:
        return [n for n in names if n in trace]

    panels: list[Panel] = []
    if have(sets.pressures):
        panels.append({"series": [(n, t, trace[n] / BAR) for n in have(sets.pressures)],
                       "ylabel": "pressure, bar", "shade": shades})  # fmt: skip
    if have(sets.speeds):
        panels.append({"series": [(n, t, trace[n] / RPM) for n in have(sets.speeds)],
                       "ylabel": "speed, rpm", "shade": shades})  # fmt: skip
    if "a/vehicle" in trace:
        panels.append({"series": [("a/vehicle", t, trace["a/vehicle"])],
                       "ylabel": "acceleration, m/s²", "shade": shades, "height": 140})  # fmt: skip
    gears = [n for n in ("gear/actual", "egs/gear_target") if n in trace]
    if gears:
        panels.append({"series": [(n, t, trace[n]) for n in gears], "ylabel": "gear",
                       "shade": shades, "height": 110})  # fmt: skip
    modes = [f"mode/{e}" for e in sets.elements if f"mode/{e}" in trace]
    if modes:
        # one lane per element: its mode (-1 backward, 0 stuck, 1 forward, 2 free) around it
        series = [(m, t, trace[m] * 0.2 + 2.0 * k) for k, m in enumerate(modes)]
        panels.append({"series": series, "ylabel": "modes (lanes)", "xlabel": "t, s",
                       "shade": shades, "height": 160})  # fmt: skip
    elif panels:
        panels[-1]["xlabel"] = "t, s"
    if not panels:
        return "<p>(no trace)</p>"
    return subplots(panels, name, width=1000)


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


def _kpi_table(entry: Entry) -> str:
    shifts = entry.get("shifts", [])
    if not shifts:
        return ""
    cols = ("t_command", "shift_s", "reaction_s", "slip_s", "peak_jerk", "accel_p2p",
            "torque_hole", "lockup_overshoot", "flare_rpm", "tie_up_s", "excess_tie_up_s",
            "lockin_jerk")  # fmt: skip
    head = "".join(f"<th>{c}</th>" for c in ("shift", "kind", *cols, "peak bar", "slip energy J"))
    rows = []
    for s in shifts:
        cells = [f"{s['frm']}→{s['to']}", str(s.get("kind", ""))]
        cells += ["–" if s.get(c) is None else _rounded(s[c]) for c in cols]
        cells.append(", ".join(f"{k} {v:.3g}" for k, v in s.get("oncoming_peak_bar", {}).items()))
        cells.append(", ".join(f"{k} {v:.4g}" for k, v in s.get("slip_energy_j", {}).items()))
        rows.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
    return f'<table class="kpi"><tr>{head}</tr>{"".join(rows)}</table>'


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


def build_html(run_dir: Path, plots: dict[str, str] | None = None) -> Path:
    """Write report.html into the run folder from its summary.json and traces (or the plots
    already drawn, by scenario)."""

    doc = json.loads((run_dir / "summary.json").read_text())
    entries = doc["scenarios"]
    counts = ", ".join(f"{n} {v}" for v, n in doc.get("counts", {}).items())
    rows = []
    for e in entries:
        v = e["verdict"]
        em = e.get("emergency")
        notes = "; ".join(e.get("failures", []))
        rows.append(
            f'<tr class="{v}"><td><a href="#{html.escape(e["name"])}">{html.escape(e["name"])}'
            f"</a></td><td>{v}</td><td>{html.escape(' '.join(e.get('gear_sequence', [])))}</td>"
            f"<td>{'' if em is None else f'{em:.2f} s'}</td><td>{html.escape(notes)}</td></tr>"
        )
    sections = []
    drawn = plotted(entries)
    for e in entries:
        body = (plots or {}).get(e["name"], "") if e["name"] in drawn else ""
        if not body and e.get("trace") and e["name"] in drawn:
            trace = load_trace(run_dir / e["trace"])
            sets = recorded_sets(e)
            body = scenario_plots(e["name"], e.get("shifts", []), e.get("faults", []), trace, sets)
        faults = ", ".join(f"{f['fault']} on {f['target']} from {f['start']:g} s"
                           for f in e.get("faults", []))  # fmt: skip
        faults = f" — faults: {faults}" if faults else ""
        sections.append(
            f'<section id="{html.escape(e["name"])}"><h2>{html.escape(e["name"])} '
            f'<span class="{e["verdict"]}">{e["verdict"]}</span></h2>'
            f"<p>{html.escape(e.get('file', '') + faults)}"
            f"</p>{_kpi_table(e)}{_load_effect_table(e)}{_against_table(e)}{body}</section>"
        )

    defs = "".join(
        f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>"
        for k, v in doc.get("kpi_definitions", DEFINITIONS).items()
    )
    page = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>gbtest report {html.escape(run_dir.name)}</title><style>{CSS}</style></head>"
        f"<body><h1>gbtest report {html.escape(run_dir.name)}</h1>{_run_line(doc)}"
        f"<p>{html.escape(counts)}</p>"
        f"{sweep_sections(doc)}<table><tr><th>scenario</th><th>verdict</th><th>gears</th><th>emergency</th>"
        f"<th>notes</th></tr>{''.join(rows)}</table>{''.join(sections)}"
        f"<h2>KPI definitions</h2><dl>{defs}</dl></body></html>\n"
    )
    out = run_dir / "report.html"
    write_atomic(out, page)
    return out
