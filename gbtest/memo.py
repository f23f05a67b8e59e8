"""What a process keeps between the runs it makes: the loads and derivations that are pure
functions of data files and parameters (a network, a circuit, a calibration, a DBC's
compiled codec, a network's mode systems), kept by a hash of their content.

A sweep's variants differ in calibration, faults, seeds and a few parameters; the gearbox
they run on is the same. Without this each variant reads and validates the same files again
and tabulates the same 2^elements mode systems (about half a second a variant). With it,
each process (in-process, a ``-j`` worker, a Dask worker: this module's state is the
process's) derives them once per content.

An entry is valid only while its content is: besides the key the caller gives (the
parameters that shape the value, the paths asked for), it records the digest of every file
its build named with ``depends_on``, and a lookup hashes those files again. A file edited
between two runs, under the same path, misses. Each kind is a small LRU, so a sweep over many
gearboxes holds only the last few. ``GBTEST_MEMO=off`` in the environment turns it off.

A cached value is shared. The values that a run changes (a network's friction elements take
its faults and the oil's temperature, a circuit's components their faults) and a calibration
are handed out as copies by their loaders (``copy.deepcopy`` of the entry, a millisecond
against tens for the load); only what nothing writes (the mode operators, read by the
compiled kernel; a DBC's codec) is handed out as it is.
"""

from __future__ import annotations

import hashlib
import os
import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable, Iterable
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, TypeVar

import numpy as np

V = TypeVar("V")

ENTRIES = 4  # per kind: a sweep runs on one gearbox or a few
OFF = "GBTEST_MEMO"  # =off: every load afresh (to rule the memo out, and for the tests)


def hash_files(
    h: Any, paths: Iterable[Path], root: Path | None = None,
    content: Callable[[Path], bytes] = Path.read_bytes,
) -> Any:  # fmt: skip
    """Feed each file's name (relative to root, where given) and content to the hash h; h.
    The one way gbtest hashes files: run ids (``gbtest.scenario.ids``) and the entries here."""
    for path in paths:
        h.update(str(path.relative_to(root) if root is not None else path).encode())
        h.update(content(path))
    return h


def file_digest(path: Path) -> str | None:
    """SHA-256 of a file's bytes; None where there is no file to read (its absence is part
    of what a load found)."""
    try:
        return str(hash_files(hashlib.sha256(), [path]).hexdigest())
    except OSError:
        return None


def array_digest(*arrays: np.ndarray) -> str:
    """SHA-256 over the dtype, shape and bytes of each array: equal arrays, equal digest."""
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}|{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


# -- which files a build read ----------------------------------------------------------------
Files = dict[str, str | None]  # resolved path -> digest
_reading: ContextVar[list[Files] | None] = ContextVar("gbtest_memo_reading", default=None)


def depends_on(path: Path) -> None:
    """Record that the value being built depends on this file (its content, or its
    absence). Call it before reading the file: an edit after the digest is taken then makes
    the entry miss, never a stale hit. Outside a build, nothing."""
    stack = _reading.get()
    if stack:
        p = str(Path(path).resolve())
        stack[-1][p] = file_digest(Path(p))


def _still(files: Files) -> bool:
    return all(file_digest(Path(p)) == d for p, d in files.items())


@dataclass
class Stats:
    hits: int = 0
    misses: int = 0


@dataclass
class Memo(Generic[V]):
    """One kind of kept value: at most ``size`` entries, the least recently used dropped."""

    kind: str
    size: int = ENTRIES
    stats: Stats = field(default_factory=Stats)
    _entries: OrderedDict[Hashable, tuple[Files, V]] = field(
        default_factory=OrderedDict, repr=False
    )
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def get(self, key: Hashable, build: Callable[[], V]) -> V:
        """The value kept under key whose files are unchanged, else ``build()`` kept. The
        files of the value count as read by an enclosing build too (a network whose gearbox
        is another network's)."""
        if os.environ.get(OFF) == "off":
            return build()
        with self._lock:
            found = self._entries.get(key)
            if found is not None:
                self._entries.move_to_end(key)
        if found is not None and _still(found[0]):
            self.stats.hits += 1
            _inherit(found[0])
            return found[1]
        self.stats.misses += 1
        stack = _reading.get()
        token = _reading.set([*(stack or []), {}])
        try:
            value = build()
            files = (_reading.get() or [{}])[-1]
        finally:
            _reading.reset(token)
        with self._lock:
            self._entries[key] = (files, value)
            self._entries.move_to_end(key)
            while len(self._entries) > self.size:
                self._entries.popitem(last=False)
        _inherit(files)
        return value

    def __len__(self) -> int:
        return len(self._entries)

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()
        self.stats = Stats()


def _inherit(files: Files) -> None:
    stack = _reading.get()
    if stack:
        stack[-1].update(files)


_kinds: dict[str, Memo[Any]] = {}


def memo(kind: str, size: int = ENTRIES) -> Memo[Any]:
    """The process's memo of this kind (made on first use)."""
    if kind not in _kinds:
        _kinds[kind] = Memo(kind, size)
    return _kinds[kind]


def kinds() -> dict[str, Memo[Any]]:
    """Every kind made so far, by name (for tests and benchmarks)."""
    return dict(_kinds)


def clear() -> None:
    """Forget every kept value (a process that must load afresh)."""
    for m in _kinds.values():
        m.clear()
