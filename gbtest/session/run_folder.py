"""A run folder while a run writes into it: checked before anything runs, held by one run
at a time.

Two runs into one folder interleave their journals and overwrite each other's traces, so a
run holds an advisory lock on ``.gbtest.lock`` in the folder (with its pid in it, for the
message) for as long as it writes; the operating system drops the lock when the holder dies,
so a killed run leaves nothing to clean up.
"""

from __future__ import annotations

import errno
import os
import sys
import tempfile
from pathlib import Path

from gbtest.errors import GbtestError

if sys.platform == "win32":
    import msvcrt
else:
    import fcntl

LOCK = ".gbtest.lock"
SUBFOLDERS = ("traces", "can", "rerun")  # what a run writes into, below the folder
# what a full or failing disk says, as against a folder the user named wrongly
DISK_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EROFS}


class WriteFailed(GbtestError):
    """The run folder could not be written during the run (exit code 3: infrastructure);
    what was written before stays."""

    exit_code = 3


def check_writable(out: Path) -> None:
    """That a run can write into ``out`` (a folder, or one it can make): one line, exit 2,
    before any scenario runs."""
    try:
        _writable(out)
    except OSError as exc:  # a name no file system holds, a folder it may not look into
        raise GbtestError(f"--out {out}: {exc.strerror or exc}") from None


def _writable(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise GbtestError(f"--out {out}: is a file, expected a folder")
    for sub in SUBFOLDERS:
        inner = out / sub
        if inner.exists() and not inner.is_dir():
            raise GbtestError(
                f"--out {out}: {inner} is a file; a run writes its {sub} into a folder there"
            )
    base = out
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise GbtestError(f"--out {out}: {base} is a file, expected a folder")
    try:
        with tempfile.TemporaryFile(dir=base):
            pass
    except OSError as exc:
        raise GbtestError(f"--out {out}: cannot write into {base}: {exc.strerror}") from None


def write_failed(out: Path, exc: OSError) -> WriteFailed:
    what = f" {exc.filename}" if exc.filename else ""
    return WriteFailed(
        f"--out {out}: cannot write{what}: {exc.strerror or exc}; the reports of the "
        "scenarios that finished stay"
    )


class FolderLock:
    """Held by the run writing into the folder; a second run is refused (exit 2) naming the
    holder."""

    def __init__(self, out: Path) -> None:
        self.path = out / LOCK
        self._fd: int | None = None

    def acquire(self) -> FolderLock:
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            _lock(fd)
        except OSError:
            try:
                holder = os.read(fd, 32).decode(errors="replace").strip() or "?"
            except OSError:  # Windows' lock bars reading as well
                holder = "?"
            os.close(fd)
            raise GbtestError(
                f"--out {self.path.parent}: another gbtest run (pid {holder}) is writing into "
                "it; wait for it to end or choose another folder"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing drops the lock
            self._fd = None


def _lock(fd: int) -> None:
    """An exclusive lock on the open file, at once or OSError."""
    if sys.platform == "win32":
        msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
    else:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
