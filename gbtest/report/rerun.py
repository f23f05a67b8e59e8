"""rerun recordings of a run (``--rerun``): one ``.rrd`` per scenario with a blueprint
(pressures; speeds and torques; gear and element modes; vehicle motion; the CAN frames and the
fault, shift and mode events as text logs), on the simulated-time timeline ``sim_time``.

rerun's Python API changes between releases; this module pins 0.41 (docs/ecosystem.md
§3) and is the one place that touches it.
"""

from __future__ import annotations

import time
from collections import defaultdict, deque
from collections.abc import Callable, Mapping
from functools import partial
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from gbtest.errors import GbtestError

TIMELINE = "sim_time"
Rows = list[tuple[float, str]]  # a text log: (t in s, text)
GROUPS = {"p/": "pressure", "w/": "speed", "tau/": "torque", "mode/": "mode", "gear/": "gear",
          "egs/": "egs", "v/": "vehicle", "a/": "vehicle"}  # fmt: skip


def entity(signal: str) -> str | None:
    """Trace signal -> entity path: p/A -> /pressure/A, a/vehicle -> /vehicle/a."""
    for prefix, group in GROUPS.items():
        if signal.startswith(prefix):
            rest = signal[len(prefix) :].replace("/", "_")
            leaf = prefix.rstrip("/") if group == "vehicle" else rest
            return f"/{group}/{leaf}"
    return None


def _rr() -> ModuleType:  # the rerun SDK, an optional extra imported where used
    try:
        import rerun as rr
    except ImportError:
        raise GbtestError(
            "--rerun needs the rerun SDK: pip install -e '.[viz]' (rerun-sdk 0.41)"
        ) from None
    return rr


def _blueprint() -> Any:
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Vertical(
            rrb.TimeSeriesView(origin="/pressure", name="Pressures, Pa"),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/speed", name="Speeds, rad/s"),
                rrb.TimeSeriesView(origin="/torque", name="Element torques, N·m"),
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/gear", name="Gear"),
                rrb.TimeSeriesView(origin="/mode", name="Element modes"),
                rrb.TimeSeriesView(origin="/vehicle", name="Vehicle"),
            ),
            rrb.Horizontal(
                rrb.TextLogView(origin="/events", name="Events"),
                rrb.TextLogView(origin="/can", name="CAN frames"),
            ),
            row_shares=[3, 2, 2, 2],
        ),
        collapse_panels=True,
    )


def _send_signals(
    rec: Any, trace: Mapping[str, np.ndarray], sent: dict[str, int], first_row: int = 0
) -> None:
    """The rows of each signal not yet sent (``trace``: the rows from ``first_row`` on;
    ``sent``: the rows sent so far by signal, updated)."""
    t = np.asarray(trace["t"], dtype=float)
    for signal, values in trace.items():
        _send_signal(rec, signal, t, values, first_row, sent)
    sent["t"] = max(sent.get("t", 0), first_row + len(t))


def _send_signal(
    rec: Any, signal: str, t: np.ndarray, values: np.ndarray, first_row: int, sent: dict[str, int]
) -> None:
    """One signal's rows not yet sent; its first rows also name its series."""
    ep = entity(signal)
    start = max(sent.get(signal, 0) - first_row, 0)
    if ep is None or signal == "t" or start >= len(t):
        return
    rr = _rr()
    if signal not in sent:
        rec.log(ep, rr.SeriesLines(names=signal), static=True)
    rec.send_columns(
        ep,
        indexes=[rr.TimeColumn(TIMELINE, duration=t[start:])],
        columns=rr.Scalars.columns(scalars=np.asarray(values[start:], dtype=float)),
    )
    sent[signal] = first_row + len(t)


def _send_logs(rec: Any, events: Rows, can_frames: Rows | None) -> None:
    rr = _rr()
    for origin, rows in (("/events", events), ("/can", can_frames or [])):
        if rows:
            rec.send_columns(
                origin,
                indexes=[rr.TimeColumn(TIMELINE, duration=np.array([r[0] for r in rows]))],
                columns=rr.TextLog.columns(text=[r[1] for r in rows]),
            )


def write_rrd(
    path: Path,
    name: str,
    trace: dict[str, np.ndarray],
    events: Rows,
    can_frames: Rows | None = None,
) -> Path:
    """The recording of one scenario: every signal of the trace, and the text logs."""
    rr = _rr()
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("gbtest", recording_id=name)
    rec.save(str(path))
    rec.send_blueprint(_blueprint())
    _send_signals(rec, trace, {})
    _send_logs(rec, events, can_frames)
    rec.flush()
    del rec
    return path


class LiveRecording:
    """One scenario streamed to a rerun viewer (or server) at ``url`` as it runs: the rows
    of its trace as they come (``send``), the rest and the text logs when it ends
    (``finish``). A viewer that goes away costs the run nothing: the SDK drops what it
    cannot deliver."""

    def __init__(self, url: str, name: str, run: str) -> None:
        rr = _rr()
        # one recording per scenario of the run: the viewer lists them side by side
        self.rec = rr.RecordingStream("gbtest", recording_id=f"{run}/{name}")
        self.rec.connect_grpc(url)
        self.rec.send_blueprint(_blueprint())
        self.sent: dict[str, int] = {}
        self.sends = 0  # how many times rows went out
        self.closed = False
        self._pieces: deque[Callable[[], None]] = deque()  # send_later's, not yet done
        self._piece_s = 2e-4  # what a piece takes, a running mean (a first guess)
        self.pieces_done = 0

    def send(self, rows: Mapping[str, np.ndarray]) -> None:
        """The trace's rows from ``rows_sent()`` on."""
        if len(rows.get("t", ())):
            _send_signals(self.rec, rows, self.sent, self.rows_sent())
            self.sends += 1

    def send_later(self, source: Callable[[int], Mapping[str, np.ndarray]]) -> None:
        """As ``send``, in pieces that ``work`` does in a paced loop's slack: reading the
        rows is one piece, each signal's sending another (a piece takes 0.1-0.5 ms, the
        whole 10 ms or more, which a 1 ms deadline cannot wait for)."""
        if not self._pieces:
            self._pieces.append(lambda: self._read(source))

    def _read(self, source: Callable[[int], Mapping[str, np.ndarray]]) -> None:
        first = self.rows_sent()
        rows = source(first)
        t = np.asarray(rows.get("t", ()), dtype=float)
        if not len(t):
            return
        self.sent["t"] = first + len(t)
        self.sends += 1
        for signal, values in rows.items():
            self._pieces.append(
                partial(_send_signal, self.rec, signal, t, values, first, self.sent)
            )

    def work(self, slack_s: float) -> None:
        """Pieces of ``send_later`` while one fits in the time left: twice what a piece
        has taken lately (a running mean, so that one slow piece, the first with its
        connection, does not stop the rest)."""
        end = time.perf_counter() + slack_s
        while self._pieces and time.perf_counter() + 2.0 * self._piece_s < end:
            t0 = time.perf_counter()
            self._pieces.popleft()()
            self._piece_s += 0.2 * (time.perf_counter() - t0 - self._piece_s)
            self.pieces_done += 1
        if self._pieces:
            # a slow piece (the first, with its connection; one the collector interrupted)
            # must not keep the rest waiting for a slack that never comes: the estimate
            # comes down while nothing runs, about 5 % a millisecond
            self._piece_s *= 0.95

    def rows_sent(self) -> int:
        return self.sent.get("t", 0)

    def finish(
        self, trace: Mapping[str, np.ndarray], events: Rows, can_frames: Rows | None
    ) -> None:
        """The whole trace's rows not yet sent (and its signals not streamed), the logs."""
        self._pieces.clear()
        _send_signals(self.rec, trace, self.sent)
        _send_logs(self.rec, events, can_frames)
        self.close()

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.rec.flush(timeout_sec=5.0)
            self.rec.disconnect()


def _chunks(path: Path, recording: str | None) -> Any:
    """The chunks of a file's recording (the one whose id ends with ``recording``, where a
    viewer's saved stream holds several); stream(), not store(): such a file has no footer."""
    reader = _rr().chunk.RrdReader(str(path))
    if recording is None:
        return reader.stream()
    found = [s for s in reader.recordings() if s.recording_id.endswith(recording)]
    if len(found) != 1:
        raise GbtestError(f"{path}: {len(found)} recordings named {recording!r}")
    return reader.stream(store=found[0])


def read_scalars(
    path: Path, prefix: str = "/", recording: str | None = None
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{entity path: (t in s, values)} of every temporal scalar series in a recording."""
    acc: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = defaultdict(lambda: ([], []))
    for ch in _chunks(path, recording).filter(is_static=False, components="Scalars:scalars"):
        if not ch.entity_path.startswith(prefix):
            continue
        rb = ch.to_record_batch()
        ts, vs = acc[ch.entity_path]
        ts.append(rb.column(TIMELINE).cast("int64").to_numpy() / 1e9)
        vs.append(rb.column("Scalars:scalars").flatten().to_numpy())
    out = {}
    for ep, (ts, vs) in acc.items():
        tt, vv = np.concatenate(ts), np.concatenate(vs)
        order = np.argsort(tt, kind="stable")
        out[ep] = (tt[order], vv[order])
    return out


def read_text(path: Path, origin: str, recording: str | None = None) -> list[str]:
    out: list[str] = []
    for ch in _chunks(path, recording).filter(content=origin):
        rb = ch.to_record_batch()
        if "TextLog:text" in rb.schema.names:
            out += rb.column("TextLog:text").flatten().to_pylist()
    return out
