"""The real-time settings of a paced run: asked for, kept while it runs, restored after, and
left out with the reason where the process may not have them."""

from __future__ import annotations

import gc
import os
import weakref
from pathlib import Path

import pytest

from gbtest.errors import InputError
from gbtest.run import realtime
from gbtest.run.realtime import RtSettings

linux = pytest.mark.skipif(not hasattr(os, "sched_setscheduler"), reason="Linux scheduling")


@linux
def test_the_settings_hold_inside_and_are_undone_after() -> None:
    cpus = os.sched_getaffinity(0)
    policy = os.sched_getscheduler(0)
    with realtime.applied(RtSettings(priority=10, cpu=min(cpus))) as got:
        assert got.gc_frozen and not gc.isenabled() and gc.get_freeze_count() > 0
        assert got.cpu == min(cpus) and os.sched_getaffinity(0) == {min(cpus)}
        if got.sched_fifo:
            assert os.sched_getscheduler(0) == os.SCHED_FIFO
            assert os.sched_getparam(0).sched_priority == 10
        else:  # a process without CAP_SYS_NICE: said, and left out
            assert any("SCHED_FIFO priority 10: not permitted" in r for r in got.refused)
        assert got.mlockall or any(r.startswith("mlockall:") for r in got.refused)
    assert gc.isenabled() and gc.get_freeze_count() == 0
    assert os.sched_getaffinity(0) == cpus and os.sched_getscheduler(0) == policy


def test_off_asks_for_nothing() -> None:
    with realtime.applied(RtSettings.off()) as got:
        assert gc.isenabled()
        assert got.as_dict() == {"sched_fifo": 0, "cpu": None, "mlockall": False,
                                 "gc_frozen": False, "refused": []}  # fmt: skip


@linux
def test_a_scheduler_the_process_may_not_have_is_left_out_with_the_reason(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def refuse(*_: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    with realtime.applied(RtSettings(lock_memory=False)) as got:
        assert got.sched_fifo == 0
        assert got.refused == ["SCHED_FIFO priority 80: not permitted (needs CAP_SYS_NICE, or "
                               "an rtprio limit in /etc/security/limits.conf)"]  # fmt: skip


def test_bad_values_are_input_errors() -> None:
    with pytest.raises(InputError, match=r"--rt-priority: expected 0 \(off\) to 99, got 120"):
        realtime.check(RtSettings(priority=120))
    if hasattr(os, "sched_getaffinity"):
        with pytest.raises(InputError, match="--cpu: expected one of the CPUs this process"):
            realtime.check(RtSettings(cpu=max(os.sched_getaffinity(0)) + 64))


@pytest.mark.skipif(not Path("/proc/stat").exists(), reason="no /proc/stat on this platform")
def test_the_hosts_share_of_a_cpu_is_read_and_only_grows() -> None:
    first, again = realtime.steal_ms(0), realtime.steal_ms(0)
    assert first is not None and again is not None and 0.0 <= first <= again
    assert realtime.steal_ms(None) is not None
    assert realtime.steal_ms(10_000) is None  # no such CPU


def test_the_collector_is_off_inside_and_as_it_was_after() -> None:
    assert gc.isenabled()
    with realtime.collector_off():
        assert not gc.isenabled()
    assert gc.isenabled()
    gc.disable()
    try:
        with realtime.collector_off():
            assert not gc.isenabled()
        assert not gc.isenabled()  # off before: not turned on by it
    finally:
        gc.enable()
    with pytest.raises(RuntimeError), realtime.collector_off():
        raise RuntimeError  # undone on the way out of a failed loop too
    assert gc.isenabled()


class _Node:
    """A gc-tracked object that can hold a cycle."""

    def __init__(self) -> None:
        self.other: object = None


def test_a_cycle_dropped_in_a_loop_is_collected_by_the_collectors_own_passes_after() -> None:
    """No garbage is parked where the collector never looks again (gc.freeze/unfreeze on the
    way out did that: a sweep's worker grew without bound)."""
    gc.collect()
    with realtime.collector_off():
        a, b = _Node(), _Node()
        a.other, b.other = b, a
        gone = weakref.ref(a)
        del a, b
    kept = [[None] for _ in range(20_000)]  # the next run's allocations: the collector runs
    assert gone() is None and len(kept) == 20_000
