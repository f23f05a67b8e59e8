"""rerun recordings of a run (``--rerun``): one ``.rrd`` per scenario with a blueprint
(pressures; speeds and torques; gear and element modes; vehicle motion; the CAN frames and the
fault, shift and mode events as text logs), on the simulated-time timeline ``sim_time``.

rerun's Python API changes between releases; this module pins 0.41 (docs/ecosystem.md
§3) and is the one place that touches it.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from types import ModuleType

import numpy as np

from gbtest.errors import GbtestError

TIMELINE = "sim_time"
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


def write_rrd(
    path: Path,
    name: str,
    trace: dict[str, np.ndarray],
    events: list[tuple[float, str]],
    can_frames: list[tuple[float, str]] | None = None,
) -> Path:
    """The recording of one scenario: every signal of the trace, and the text logs."""
    rr = _rr()
    import rerun.blueprint as rrb

    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("gbtest", recording_id=name)
    rec.save(str(path))
    rec.send_blueprint(
        rrb.Blueprint(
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
    )
    t = trace["t"]
    for signal, values in trace.items():
        ep = entity(signal)
        if ep is None or signal == "t":
            continue
        rec.log(ep, rr.SeriesLines(names=signal), static=True)
        rec.send_columns(
            ep,
            indexes=[rr.TimeColumn(TIMELINE, duration=t)],
            columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
        )
    for origin, rows in (("/events", events), ("/can", can_frames or [])):
        if rows:
            rec.send_columns(
                origin,
                indexes=[rr.TimeColumn(TIMELINE, duration=np.array([r[0] for r in rows]))],
                columns=rr.TextLog.columns(text=[r[1] for r in rows]),
            )
    rec.flush()
    del rec
    return path


def read_scalars(path: Path, prefix: str = "/") -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{entity path: (t in s, values)} of every temporal scalar series in a recording."""
    rr = _rr()
    acc: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = defaultdict(lambda: ([], []))
    store = rr.chunk.RrdReader(str(path)).store()
    for ch in store.stream().filter(is_static=False, components="Scalars:scalars"):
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


def read_text(path: Path, origin: str) -> list[str]:
    rr = _rr()
    out: list[str] = []
    for ch in rr.chunk.RrdReader(str(path)).store().stream().filter(content=origin):
        rb = ch.to_record_batch()
        if "TextLog:text" in rb.schema.names:
            out += rb.column("TextLog:text").flatten().to_pylist()
    return out
