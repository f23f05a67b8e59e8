"""Where the lock-step loop's time goes, per controller cycle: a separate run of the closed
loop whose parts are wrapped in timers (``gbtest bench loop --profile``).

The parts: the plant's advance, the I/O unit's send and receive, the EGS's receive, its
control (watchdog and controller step) and its send, and the bus (every send and drain the
two nodes make on their ports, the CAN log's recording included). Each part's time is its
own, without the parts it calls (an I/O send's frames on the bus count as bus); what no
part covers (the loop itself, its progress tick) is "loop". The timers cost a few tenths of
a microsecond per call, about thirty calls per cycle: the profiled cycle is slower than an
unprofiled one, which is why the real-time factor comes from runs without them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from gbtest.run.closed_loop import ClosedLoop

PARTS = ("plant", "io_send", "io_receive", "egs_receive", "controller", "egs_send", "bus",
         "loop")  # fmt: skip


@dataclass
class Timers:
    """Each part's own time (s), the time of the parts it called taken out."""

    own: dict[str, float] = field(default_factory=lambda: dict.fromkeys(PARTS, 0.0))
    _stack: list[list[float]] = field(default_factory=list)  # [start, time in callees]

    def wrap(self, part: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        clock, stack, own = time.perf_counter, self._stack, self.own

        def timed(*args: Any) -> Any:
            frame = [clock(), 0.0]
            stack.append(frame)
            try:
                return fn(*args)
            finally:
                total = clock() - frame[0]
                stack.pop()
                own[part] += total - frame[1]
                if stack:
                    stack[-1][1] += total

        return timed


def _instrument(loop: ClosedLoop, t: Timers) -> None:
    """Wrap the loop's parts, on the instances only (the classes stay as they are)."""
    egs = loop.egs
    assert egs is not None, "a profile of the loop needs the virtual EGS"
    loop.plant.advance = t.wrap("plant", loop.plant.advance)  # type: ignore[method-assign]
    loop.io.send = t.wrap("io_send", loop.io.send)  # type: ignore[method-assign]
    loop.io.receive = t.wrap("io_receive", loop.io.receive)  # type: ignore[method-assign]
    egs._receive = t.wrap("egs_receive", egs._receive)  # type: ignore[method-assign]
    egs._send = t.wrap("egs_send", egs._send)  # type: ignore[method-assign]
    egs.cycle = t.wrap("controller", egs.cycle)  # type: ignore[method-assign]
    for port in (loop.harness_bus, egs.bus):
        port.send = t.wrap("bus", port.send)  # type: ignore[method-assign]
        port.send_all = t.wrap("bus", port.send_all)  # type: ignore[method-assign]
        port.drain = t.wrap("bus", port.drain)  # type: ignore[method-assign]


def profile_loop(make: Callable[[], ClosedLoop], duration: float) -> dict[str, float]:
    """µs per controller cycle of each part in one profiled run, and their sum."""
    loop = make()
    timers = Timers()
    _instrument(loop, timers)
    t0 = time.perf_counter()
    loop.run(duration)
    wall = time.perf_counter() - t0
    cycles = round(duration / loop.cal.cycle_s)
    own = timers.own
    own["loop"] = wall - sum(own.values())
    per = {part: 1e6 * own[part] / cycles for part in PARTS}
    return per | {"total": 1e6 * wall / cycles}
