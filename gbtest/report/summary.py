"""summary.json (every verdict, machine-readable) and the traces (NPZ, one file per scenario).

Each scenario's entry is appended to the journal ``results.jsonl`` as soon as it finishes (one
line, flushed), so an interrupted run, even a killed one, keeps the results of the scenarios
that completed. The journal is the only place the entries are held: the writer keeps, per
entry, its position and where its line lies in the journal (16 bytes), the counts, and the
plots of at most ``MAX_SWEEP_PLOTS`` variants per sweep, so a sweep of 10,000 variants costs
the client no more memory than one of 100. ``summary.json`` and ``junit.xml`` are rebuilt from
the journal, one entry at a time, at the end and while the run goes on: at most once a second
and never taking more than a twentieth of the run's time (each rebuild reads the whole
journal; rewriting them for each of a sweep's thousands of variants would cost the client
more than the scheduling does).

summary.json keeps one entry per line inside its ``scenarios`` list (the rest indented), so
that ``iter_summary`` reads it back one entry at a time; any other layout of the same JSON
is read whole.
"""

from __future__ import annotations

import bisect
import json
import time
from array import array
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO

import can
import numpy as np

from gbtest import __version__
from gbtest.can.record import write_logs
from gbtest.paths import temporary_beside
from gbtest.report.entries import JOURNAL, SCENARIOS_LINE, iter_journal, iter_summary
from gbtest.report.html import MAX_SWEEP_PLOTS
from gbtest.report.junit import JunitWriter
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


WRITE_EVERY_S = 1.0
WRITE_SHARE = 0.05  # of the run's wall time, at most, rebuilding summary.json and junit.xml


def read_earlier(out: Path) -> tuple[list[Entry], Entry]:
    """The entries of an earlier run in this folder (summary.json, then what the journal
    adds: a killed run's last results are there only), and its sweeps."""
    entries: dict[str, Entry] = {}
    sweeps: Entry = {}
    summary = out / "summary.json"
    if summary.is_file():
        header, old = iter_summary(summary)
        sweeps = dict(header.get("sweeps", {}))
        entries = {e["id"]: e for e in old if isinstance(e, dict) and e.get("id")}
    for _, e in iter_journal(out):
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
        """``kept``: (position, entry) of an earlier run that --resume keeps: the journal
        starts with them, and the first summary.json holds them. ``sweeps``: the layout
        (axes, heat maps) of each sweep in the run, for the report. Positions order the
        entries (``session.resume``); an entry added without one goes after the others."""
        self.out = out
        # per entry, in the order they came: its position in the run and where its JSON
        # lies in the journal (offset, length): all the writer holds of it
        self._positions = array("q")
        self._offsets = array("q")
        self._lengths = array("q")
        self._last = -1  # the highest position so far
        self.counts: dict[str, int] = {}
        self.write_s = 0.0  # wall time spent writing reports
        # scenario -> its plots, drawn where it ran: all of a plain scenario's, of a sweep's
        # those of the MAX_SWEEP_PLOTS lowest positions (report.html draws no more)
        self.plots: dict[str, str] = {}
        self._plotted: dict[str | None, list[tuple[int, str]]] = {}  # sweep -> (position, name)
        self.sweeps = dict(sweeps or {})
        self._written = 0.0  # when summary.json was last written
        self._rebuild_s = 0.0  # how long its last rebuild took
        self._started = time.monotonic()
        self.run = run_metadata()  # when, where, what command and which versions
        (out / "traces").mkdir(parents=True, exist_ok=True)
        self._journal: IO[bytes] = (out / JOURNAL).open("wb")
        self._reader: IO[bytes] = (out / JOURNAL).open("rb")
        for position, entry in sorted(kept, key=lambda pe: pe[0]):
            self._append(position, entry)
        self._write()

    def add(
        self,
        r: ScenarioResult,
        position: int | None = None,
        extra: Entry | None = None,
    ) -> None:
        t0 = time.perf_counter()
        trace_file = r.trace_file or save_trace(trace_path(self.out, r.scenario.name), r.trace)
        sc = r.scenario
        pos = self._position(position)
        extra = extra or {}
        # the id the client derived, where it gives it: deriving it again costs ~1 ms
        rid = extra["id"] if "id" in extra else sc.run_id(r.seed, r.model, r.controller)
        if r.plot_svg is not None:
            self._keep_plot(pos, sc.name, extra.get("sweep"), r.plot_svg)
        self._insert(
            pos,
            {
                "name": sc.name,
                "id": rid,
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
                **extra,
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
        self._insert(self._position(position), entry)

    def _relative(self, logs: dict[str, Path]) -> dict[str, str] | None:
        """{format: path in the run folder} of a CAN log; None without one."""
        return {f: str(p.relative_to(self.out)) for f, p in logs.items()} or None

    def _position(self, position: int | None) -> int:
        return self._last + 1 if position is None else position

    def _keep_plot(self, pos: int, name: str, sweep: str | None, svg: str) -> None:
        """A variant's plots, kept if report.html may draw them: a sweep's lowest positions."""
        self.plots[name] = svg
        if sweep is None:
            return
        kept = self._plotted.setdefault(sweep, [])
        bisect.insort(kept, (pos, name))
        if len(kept) > MAX_SWEEP_PLOTS:
            _, dropped = kept.pop()
            self.plots.pop(dropped, None)

    def _insert(self, pos: int, entry: Entry) -> None:
        self._append(pos, entry)
        now = time.monotonic()
        # a rebuild reads the whole journal: spaced out as the journal grows
        wait = max(WRITE_EVERY_S, self._rebuild_s / WRITE_SHARE)
        if now - self._written >= wait:
            self._write()

    def _append(self, pos: int, entry: Entry) -> None:
        """The entry onto the journal (one line, flushed); where it lies, into the index."""
        body = json.dumps(entry).encode()
        head = b'{"position": %d, "entry": ' % pos
        start = self._journal.tell() + len(head)
        self._journal.write(head + body + b"}\n")
        self._journal.flush()
        self._positions.append(pos)
        self._offsets.append(start)
        self._lengths.append(len(body))
        self._last = max(self._last, pos)
        verdict = str(entry.get("verdict"))
        self.counts[verdict] = self.counts.get(verdict, 0) + 1

    def __len__(self) -> int:
        return len(self._positions)

    def entries(self) -> Iterator[Entry]:
        """Every entry, in position order (two at one position in the order they came),
        read back from the journal one at a time."""
        for raw in self._raw_entries():
            yield json.loads(raw)

    def _raw_entries(self) -> Iterator[bytes]:
        order = np.argsort(np.frombuffer(self._positions, dtype=np.int64), kind="stable")
        for i in order:
            self._reader.seek(self._offsets[i])
            yield self._reader.read(self._lengths[i])

    def close(self) -> None:
        """Write summary.json and junit.xml with every entry (at the end, or interrupted)."""
        try:
            self._write()
        finally:
            self._journal.close()
            self._reader.close()

    def _write(self) -> None:
        t0 = time.monotonic()
        header = {
            "gbtest": __version__,
            "run": self.run,
            "counts": dict(self.counts),
            "kpi_definitions": DEFINITIONS,
            "sweeps": self.sweeps,
        }
        head = json.dumps(header, indent=2)
        path = self.out / "summary.json"
        tmp = temporary_beside(path)
        junit = JunitWriter(self.out)
        try:
            with tmp.open("wb") as f:
                f.write(head[: head.rindex("}")].rstrip().encode() + b",\n")
                f.write(SCENARIOS_LINE.encode())
                first = True
                for raw in self._raw_entries():
                    f.write(raw if first else b",\n" + raw)
                    first = False
                    junit.add(json.loads(raw))
                f.write(b"\n  ]\n}\n")
            tmp.replace(path)
            junit.close()
        finally:
            tmp.unlink(missing_ok=True)
            junit.discard()
        self._written = time.monotonic()
        self._rebuild_s = self._written - t0
