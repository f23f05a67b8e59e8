"""summary.json (every verdict, machine-readable) and the traces (NPZ, one file per scenario).

Each scenario's entry is appended to the journal ``results.jsonl`` as soon as it finishes (one
line, flushed), so an interrupted run, even a killed one, keeps the results of the scenarios
that completed; ``summary.json`` and ``junit.xml`` are rewritten from the entries at most once
a second and at the end, as rewriting them for each of a sweep's hundreds of variants would
cost the client more than the scheduling does.
"""

from __future__ import annotations

import bisect
import json
import time
from collections.abc import Sequence
from pathlib import Path

import can
import numpy as np

from gbtest import __version__
from gbtest.can.record import write_logs
from gbtest.errors import InputError
from gbtest.paths import write_atomic
from gbtest.report.junit import write_junit
from gbtest.report.provenance import run_metadata
from gbtest.run.runner import ScenarioResult
from gbtest.schema import Entry
from gbtest.scoring.kpis import DEFINITIONS
from gbtest.trace import save_trace, trace_path


def new_run_dir(base: Path, prefix: str = "") -> Path:
    stamp = prefix + time.strftime("%Y%m%d-%H%M%S")
    for n in range(1000):
        d = base / (stamp if n == 0 else f"{stamp}-{n}")
        if not d.exists():
            d.mkdir(parents=True)
            return d
    raise RuntimeError("could not create a run folder")


JOURNAL = "results.jsonl"
WRITE_EVERY_S = 1.0


def read_earlier(out: Path) -> tuple[list[Entry], Entry]:
    """The entries of an earlier run in this folder (summary.json, then what the journal
    adds: a killed run's last results are there only), and its sweeps."""
    entries: dict[str, Entry] = {}
    sweeps: Entry = {}
    summary = out / "summary.json"
    if summary.is_file():
        try:
            doc = json.loads(summary.read_text())
            old, sweeps = doc["scenarios"], dict(doc.get("sweeps", {}))
        except (ValueError, KeyError, TypeError):
            raise InputError(str(summary), "", "not a gbtest summary") from None
        entries = {e["id"]: e for e in old if isinstance(e, dict) and e.get("id")}
    journal = out / JOURNAL
    if journal.is_file():
        for line in journal.read_text().splitlines():
            try:
                e = json.loads(line)["entry"]
            except (ValueError, KeyError, TypeError):
                continue  # the line a kill cut short
            if isinstance(e, dict) and e.get("id"):
                entries.pop(e["id"], None)  # the later result, at the end
                entries[e["id"]] = e
    return list(entries.values()), sweeps


class SummaryWriter:
    def __init__(
        self,
        out: Path,
        kept: Sequence[tuple[int, Entry]] = (),
        sweeps: Entry | None = None,
    ) -> None:
        """``kept``: (position, entry) of an earlier run that --resume keeps, in the file
        from the first write on, so that no moment leaves them out. ``sweeps``: the layout
        (axes, heat maps) of each sweep in the run, for the report. Positions order the
        entries (``session.resume``); an entry added without one goes after the others."""
        self.out = out
        self.entries: list[Entry] = []
        self._order: list[int] = []  # the scenarios' positions in the run, for a stable order
        self.write_s = 0.0  # wall time spent writing reports
        self.plots: dict[str, str] = {}  # scenario -> its plots, drawn where it ran
        self.sweeps = dict(sweeps or {})
        self._written = 0.0  # when summary.json was last written
        self.run = run_metadata()  # when, where, what command and which versions
        (out / "traces").mkdir(parents=True, exist_ok=True)
        for position, entry in sorted(kept, key=lambda pe: pe[0]):
            self._order.append(position)
            self.entries.append(entry)
        self._write()
        # the summary holds the kept entries now: the journal starts afresh after it
        self._journal = (out / JOURNAL).open("w", encoding="utf-8")

    def add(
        self,
        r: ScenarioResult,
        position: int | None = None,
        extra: Entry | None = None,
    ) -> None:
        t0 = time.perf_counter()
        trace_file = r.trace_file or save_trace(trace_path(self.out, r.scenario.name), r.trace)
        if r.plot_svg is not None:
            self.plots[r.scenario.name] = r.plot_svg
        sc = r.scenario
        self._insert(
            position,
            {
                "name": sc.name,
                "id": sc.run_id(r.seed, r.model, r.controller),
                "file": sc.file,
                "network": str(Path(sc.network).resolve()),
                "model": r.model,
                "tags": sc.tags,
                "variant": sc.variant,
                "seed": r.seed,
                "faults": [f.as_dict() for f in sc.faults],
                "verdict": r.verdict,
                "failures": r.failures,
                "checks": [c.to_json() for c in r.checks],
                "gear_sequence": r.gear_sequence,
                "emergency": r.emergency,
                "shifts": r.shifts,
                "events": [
                    {"t": t, "element": el, "from": old, "to": new} for t, el, old, new in r.events
                ],
                "wall_s": round(r.wall_s, 4),
                "trace": str(trace_file.relative_to(self.out)),
                "trace_files": self._relative(r.trace_files),
                "trace_sha256": r.stats.get("trace_sha256"),
                "can_log": self._relative(r.can_log),
                "t0_unix_s": r.can_start or None,  # the epoch time of t = 0 (a closed loop's)
                "against": r.against,
                "realtime": r.realtime,
                "adaptation": r.adaptation,
                "load_effect": [s.to_json() for s in r.load_effect],
                **(extra or {}),
            },
        )
        self.write_s += time.perf_counter() - t0

    def add_error(
        self,
        file: str,
        name: str,
        message: str,
        trace: dict[str, np.ndarray] | None = None,
        position: int | None = None,
        extra: Entry | None = None,
        can: tuple[list[can.Message], float, tuple[str, ...]] | None = None,
    ) -> None:
        """``extra``: e.g. the variant's id, swept values and sweep, for its heat-map cell;
        ``can``: the frames the run had exchanged, their start time and the log's formats."""
        entry: Entry = {"name": name, "file": file, "verdict": "error", **(extra or {})}
        entry["failures"] = [message]
        # what was recorded before the run broke off stays
        if trace is not None and len(trace.get("t", ())):
            path = save_trace(trace_path(self.out, name), trace)
            entry["trace"] = str(path.relative_to(self.out))
        if can is not None and can[0]:
            stem = self.out / "can" / trace_path(self.out, name).stem
            logs = write_logs(stem, *can)
            entry["can_log"], entry["t0_unix_s"] = self._relative(logs), can[1]
        self._insert(position, entry)

    def _relative(self, logs: dict[str, Path]) -> dict[str, str] | None:
        """{format: path in the run folder} of a CAN log; None without one."""
        return {f: str(p.relative_to(self.out)) for f, p in logs.items()} or None

    def _insert(self, position: int | None, entry: Entry) -> None:
        pos = (self._order[-1] + 1 if self._order else 0) if position is None else position
        k = bisect.bisect_right(self._order, pos)
        self._order.insert(k, pos)
        self.entries.insert(k, entry)
        self._journal.write(json.dumps({"position": pos, "entry": entry}) + "\n")
        self._journal.flush()
        if time.monotonic() - self._written >= WRITE_EVERY_S:
            self._write()

    def close(self) -> None:
        """Write summary.json and junit.xml with every entry (at the end, or interrupted)."""
        self._write()
        self._journal.close()

    def _write(self) -> None:
        counts: dict[str, int] = {}
        for e in self.entries:
            counts[e["verdict"]] = counts.get(e["verdict"], 0) + 1
        doc = {
            "gbtest": __version__,
            "run": self.run,
            "counts": counts,
            "kpi_definitions": DEFINITIONS,
            "sweeps": self.sweeps,
            "scenarios": self.entries,
        }
        write_atomic(self.out / "summary.json", json.dumps(doc, indent=2))
        write_junit(self.out, self.entries)
        self._written = time.monotonic()
