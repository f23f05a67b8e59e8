"""What a loop paced to the wall clock asks of the operating system, as a HIL bench does:
the real-time scheduler (``SCHED_FIFO``), its memory locked (``mlockall``), one CPU of its
own, and the garbage collector frozen.

Each setting is asked for and kept only for the paced part of the run; one the process may
not have (no ``CAP_SYS_NICE``, an ``RLIMIT_MEMLOCK`` too small, another platform) is left out
and said once, in ``refused``: the run goes on without it, and ``summary.json`` says what it
ran with.
"""

from __future__ import annotations

import ctypes
import gc
import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

from gbtest.errors import InputError

MCL_CURRENT, MCL_FUTURE = 1, 2  # sys/mman.h
Undo = Callable[[], object]  # puts back one setting
DEFAULT_PRIORITY = 80  # SCHED_FIFO 1-99: above the kernel's own threaded IRQs (50)


@dataclass(frozen=True)
class RtSettings:
    """The real-time settings of a paced run (``priority`` 0: the normal scheduler;
    ``cpu`` None: the last CPU the process may use, where it may use more than one)."""

    priority: int = DEFAULT_PRIORITY
    cpu: int | None = None
    lock_memory: bool = True
    freeze_gc: bool = True

    @classmethod
    def off(cls) -> RtSettings:
        """None of them: a paced run as a desktop process runs (for comparison)."""
        return cls(priority=0, cpu=-1, lock_memory=False, freeze_gc=False)


@dataclass
class Applied:
    """What a paced run got, for its summary."""

    sched_fifo: int = 0  # the priority it ran at (0: the normal scheduler)
    cpu: int | None = None  # the CPU it was pinned to
    mlockall: bool = False
    gc_frozen: bool = False
    refused: list[str] = field(default_factory=list)  # asked for, not permitted: why

    def as_dict(self) -> dict[str, object]:
        return {"sched_fifo": self.sched_fifo, "cpu": self.cpu, "mlockall": self.mlockall,
                "gc_frozen": self.gc_frozen, "refused": list(self.refused)}  # fmt: skip


def check(settings: RtSettings) -> None:
    """Bad values are input errors, before anything runs (exit 2)."""
    if not 0 <= settings.priority <= 99:
        raise InputError("", "--rt-priority", f"expected 0 (off) to 99, got {settings.priority}")
    allowed = _cpus()
    if settings.cpu is not None and settings.cpu < -1:
        raise InputError("", "--cpu", f"expected a CPU number or -1 (none), got {settings.cpu}")
    if settings.cpu is not None and settings.cpu >= 0 and allowed and settings.cpu not in allowed:
        cpus = ", ".join(map(str, sorted(allowed)))
        raise InputError(
            "",
            "--cpu",
            f"expected one of the CPUs this process may use ({cpus}), got {settings.cpu}",
        )


def _cpus() -> set[int]:
    return set(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else set()


def steal_ms(cpu: int | None) -> float | None:
    """The time the hypervisor has taken from this CPU (all CPUs: None) since boot, ms: the
    ``steal`` column of /proc/stat (None where there is none). On a virtual machine it is
    the stall no setting of the guest can prevent."""
    row = "cpu " if cpu is None else f"cpu{cpu} "
    try:
        with open("/proc/stat", encoding="ascii") as f:
            for line in f:
                if line.startswith(row):
                    fields = line.split()
                    if len(fields) > 8:
                        return 1e3 * int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError):
        return None
    return None


def loop_cpu(settings: RtSettings) -> int | None:
    """The CPU a paced loop with these settings is pinned to (None: not pinned)."""
    cpus = _cpus()
    if settings.cpu == -1 or not cpus or (settings.cpu is None and len(cpus) < 2):
        return None
    return settings.cpu if settings.cpu is not None else max(cpus)


@contextmanager
def pinned(cpu: int | None) -> Iterator[int | None]:
    """The calling thread on one CPU while it lasts, as a paced loop is (``cpu`` None: the
    last it may use, where it may use more than one; -1: none), restored after; the CPU, or
    None. A bad CPU is an input error (``--cpu``)."""
    settings = RtSettings(priority=0, cpu=cpu, lock_memory=False, freeze_gc=False)
    check(settings)
    with applied(settings) as got:  # the CPU alone of the paced loop's settings
        yield got.cpu


def _collector_disabled() -> Undo:
    """The collector off; what turns it on again if it was on. (Turned on again, its first
    pass walks what the loop kept, about 1.7 ms after a 6 s lock-step run. Moving that into
    the oldest generation without a pass, gc.freeze() then gc.unfreeze(), moves every young
    object of the process there, cyclic garbage too, where no full collection comes for it:
    a sweep's worker grew by about 1 MB a variant. So it is walked.)"""
    was = gc.isenabled()
    gc.disable()
    return gc.enable if was else lambda: None


@contextmanager
def collector_off() -> Iterator[None]:
    """No garbage collection while it lasts: a loop's garbage is acyclic (freed by reference
    counting), and the collector's passes over what the loop keeps (its CAN log, its status
    rows) cost a lock-step run about 2 %."""
    restore = _collector_disabled()
    try:
        yield
    finally:
        restore()


@contextmanager
def applied(settings: RtSettings) -> Iterator[Applied]:
    """The calling thread with the settings it may have, restored after."""
    got = Applied()
    undo: list[Undo] = []
    try:
        _pin(settings, got, undo)
        _schedule(settings, got, undo)
        _lock(settings, got, undo)
        if settings.freeze_gc:
            # the loop's garbage is acyclic (freed by reference counting): collect what is
            # there, keep it out of the collector's sight, and collect nothing on the clock
            gc.collect()
            gc.freeze()
            undo.append(gc.unfreeze)
            undo.append(_collector_disabled())
            got.gc_frozen = True
        yield got
    finally:
        for step in reversed(undo):
            step()


def _pin(settings: RtSettings, got: Applied, undo: list[Undo]) -> None:
    cpu = loop_cpu(settings)
    if cpu is None:
        return
    cpus = _cpus()
    os.sched_setaffinity(0, {cpu})
    got.cpu = cpu
    undo.append(lambda: os.sched_setaffinity(0, cpus))


def _schedule(settings: RtSettings, got: Applied, undo: list[Undo]) -> None:
    if not settings.priority:
        return
    if not hasattr(os, "sched_setscheduler"):
        got.refused.append(f"SCHED_FIFO: not on {sys.platform}")
        return
    before = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(settings.priority))
    except PermissionError:
        got.refused.append(
            f"SCHED_FIFO priority {settings.priority}: not permitted (needs CAP_SYS_NICE, "
            "or an rtprio limit in /etc/security/limits.conf)"
        )
        return
    got.sched_fifo = settings.priority
    undo.append(lambda: os.sched_setscheduler(0, *before))


def _lock(settings: RtSettings, got: Applied, undo: list[Undo]) -> None:
    if not settings.lock_memory:
        return
    if not sys.platform.startswith("linux"):
        got.refused.append(f"mlockall: not on {sys.platform}")
        return
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        err = ctypes.get_errno()
        got.refused.append(f"mlockall: {os.strerror(err)} (RLIMIT_MEMLOCK: ulimit -l)")
        return
    got.mlockall = True
    undo.append(libc.munlockall)
