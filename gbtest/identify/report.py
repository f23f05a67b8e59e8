"""What ``gbtest identify`` writes: the estimates (``identify.json``), a parameter file that a
scenario or ``gbtest run --parameters`` takes as it is (``parameters.toml``), and a report
with the recorded, nominal and fitted signals and the residuals (``identify.html``)."""

from __future__ import annotations

import html
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gbtest.identify.fit import Fit, Problem
from gbtest.report.svgplot import Panel, subplots
from gbtest.schema import Json
from gbtest.trace import Trace


@dataclass
class Validation:
    """The fitted plant on a recording the fit did not see: RMS error per signal (SI),
    with the nominal parameters and with the fitted ones."""

    file: str
    rms: dict[str, tuple[float, float]]


def as_json(fit: Fit, problem: Problem, wall_s: float, validation: Validation | None) -> Json:
    rows = []
    for i, u in enumerate(fit.unknowns):
        rows.append(
            {
                "path": u.path,
                "nominal": u.nominal,
                "estimate": float(fit.estimate[i]),
                "stderr": float(fit.stderr[i]),
                "interval_95": float(fit.interval[i]),
                "bounds": [u.lower, u.upper],
            }
        )
    out: Json = {
        "recording": problem.recording.file,
        "scenario": problem.scenario.file,
        "model": problem.model,
        "signals": problem.signals,
        "estimates": rows,
        "correlation": np.round(fit.correlation, 4).tolist(),
        "notes": fit.notes,
        "cost": fit.cost,
        "residual_sigma": fit.residual_sigma,
        "evaluations": fit.evaluations,
        "starts": [{"x0": x.tolist(), "cost": c} for x, c in fit.starts],
        "rms": {k: {"nominal": a, "fitted": b} for k, (a, b) in fit.rms.items()},
        "wall_s": wall_s,
    }
    if validation is not None:
        out["validation"] = {
            "recording": validation.file,
            "rms": {k: {"nominal": a, "fitted": b} for k, (a, b) in validation.rms.items()},
        }
    return out


def parameter_file(fit: Fit, problem: Problem) -> str:
    """A [parameters] table of the estimates (the scenario's own ones kept): a scenario, a
    sweep or ``gbtest run --parameters`` takes it as it is."""
    lines = [
        f"# fitted by gbtest identify to {problem.recording.file} ({', '.join(problem.signals)})",
        "[parameters]",
    ]
    for path, value in problem.fixed.as_dict().items():
        lines.append(f'"{path}" = {json.dumps(value)}   # set by the scenario')
    for i, u in enumerate(fit.unknowns):
        lines.append(
            f'"{u.path}" = {float(fit.estimate[i])!r}   # ±{float(fit.interval[i]):.3g} (95 %), '
            f"nominal {u.nominal:g}"
        )
    return "\n".join(lines) + "\n"


def page(fit: Fit, problem: Problem, nominal: Trace, fitted: Trace, summary: Json) -> str:
    rec = problem.recording
    figures = []
    for s in problem.signals:
        sim_n = np.interp(rec.t, nominal["t"], nominal[s])
        sim_f = np.interp(rec.t, fitted["t"], fitted[s])
        panels: list[Panel] = [
            {
                "series": [
                    ("recorded", rec.t, rec.signals[s]),
                    ("nominal", rec.t, sim_n),
                    ("fitted", rec.t, sim_f),
                ],
                "ylabel": s,
            },
            {
                "series": [
                    ("nominal - recorded", rec.t, sim_n - rec.signals[s]),
                    ("fitted - recorded", rec.t, sim_f - rec.signals[s]),
                ],
                "ylabel": f"residual {s}",
                "xlabel": "t / s",
                "height": 120,
            },
        ]
        figures.append(subplots(panels, s, name=s))
    head = "".join(
        f"<tr><td>{html.escape(u.path)}</td><td>{u.nominal:.6g}</td><td>{e:.6g}</td>"
        f"<td>±{ci:.3g}</td><td>{100 * ci / abs(e):.2g} %</td></tr>"
        for u, e, ci in zip(fit.unknowns, fit.estimate, fit.interval, strict=True)
    )
    notes = "".join(f"<li>{html.escape(n)}</li>" for n in fit.notes) or "<li>none</li>"
    names = [u.path for u in fit.unknowns]
    corr = "".join(
        "<tr><th>" + html.escape(n) + "</th>" + "".join(f"<td>{v:+.3f}</td>" for v in row) + "</tr>"
        for n, row in zip(names, fit.correlation, strict=True)
    )
    return f"""<!doctype html><html><head><meta charset="utf-8">
<title>gbtest identify: {html.escape(rec.file)}</title>
<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:2px 8px;text-align:right}}</style></head><body>
<h1>Identification of {html.escape(problem.scenario.file)} to {html.escape(rec.file)}</h1>
<p>{fit.evaluations} plant runs ({html.escape(problem.model)}), {summary["wall_s"]:.1f} s;
signals: {html.escape(", ".join(problem.signals))}; residual spread
{fit.residual_sigma:.3f} of the signals' sigma.</p>
<table><tr><th>parameter</th><th>nominal</th><th>estimate</th><th>95 %</th><th>relative</th></tr>
{head}</table>
<h2>What the recording cannot tell</h2><ul>{notes}</ul>
<h2>Correlation of the estimates</h2><table><tr><th></th>
{"".join(f"<th>{html.escape(n)}</th>" for n in names)}</tr>{corr}</table>
<h2>Signals and residuals</h2>
{"".join(figures)}
</body></html>
"""


def write(
    out: Path, fit: Fit, problem: Problem, summary: Json, nominal: Trace, fitted: Trace
) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "identify.json", out / "parameters.toml", out / "identify.html"]
    files[0].write_text(json.dumps(summary, indent=2), encoding="utf-8")
    files[1].write_text(parameter_file(fit, problem), encoding="utf-8")
    files[2].write_text(page(fit, problem, nominal, fitted, summary), encoding="utf-8")
    return files
