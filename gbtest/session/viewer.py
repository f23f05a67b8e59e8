"""The rerun viewer, started for a run to stream into (``gbtest run --rerun-live``) or on a
run folder's recordings (``gbtest view``): natively where there is a display, else rerun's
web viewer served over HTTP on this machine.

Both start the ``rerun`` program that rerun-sdk installs. A native viewer that cannot open
its window exits within a second; the start waits that long and says why, instead of
reporting success while the viewer has failed behind it.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

from gbtest.errors import GbtestError

START_S = 3.0  # a viewer alive this long after its start has opened (a failed one exits in <1 s)
WEB_PORT = 9090  # rerun's own default for its web viewer
_ERROR = re.compile(r"^Error: (.*)$", re.M)
_ADDRESS = re.compile(r"rerun(\+https?)?://[^\s/]+(:\d+)?/proxy")
MODES = ("auto", "viewer", "web")
_COLOUR = re.compile(r"\x1b\[[0-9;]*m")


class ViewerUnavailable(GbtestError):
    """No viewer can be shown here (exit code 3: the machine lacks it, not the input)."""

    exit_code = 3


def has_display() -> bool:
    """Whether a native window can open: on Linux an X or Wayland display is named."""
    if not sys.platform.startswith("linux"):
        return True
    return any(os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def program() -> str:
    """The viewer's binary itself: rerun-sdk's ``rerun`` script is a Python wrapper that
    starts it as a child, which stopping the wrapper would leave running."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        binary = Path(spec.origin).parent / ("rerun.exe" if sys.platform == "win32" else "rerun")
        if binary.is_file():
            return str(binary)
    found = shutil.which("rerun")
    if found is None:
        raise ViewerUnavailable(
            "the rerun viewer is not installed: pip install -e '.[viz]' (rerun-sdk 0.41)"
        )
    return found


@dataclass
class Viewer:
    """A viewer process: where SDKs stream to (``url``), where a browser looks (``page``)."""

    process: subprocess.Popen[bytes] | None  # None: a viewer someone else started
    url: str  # rerun+http://127.0.0.1:PORT/proxy
    page: str | None = None  # the web viewer's address; None: a native window
    owned: bool = True  # stop it when the run ends (a web server); a window stays open

    def stop(self) -> None:
        if self.process is not None and self.owned and self.process.poll() is None:
            _signal_group(self.process, signal.SIGTERM)
            try:
                self.process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                _signal_group(self.process, signal.SIGKILL)


def _signal_group(proc: subprocess.Popen[bytes], sig: signal.Signals) -> None:
    """The viewer and anything it started (it runs in a session of its own)."""
    try:
        if sys.platform == "win32":
            proc.terminate()
        else:
            os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


def _started(args: list[str], what: str) -> subprocess.Popen[bytes]:
    """The viewer process, once it has lived START_S (or the reason it did not)."""
    # a session of its own: a terminal's Ctrl-C reaches gbtest, which stops a web viewer
    # itself, and leaves a native window open
    proc = subprocess.Popen(
        args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )
    deadline = time.monotonic() + START_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raw = proc.stderr.read() if proc.stderr else b""
            err = _COLOUR.sub("", raw.decode(errors="replace"))
            found = _ERROR.findall(err)
            reason = found[-1] if found else (err.strip().splitlines() or ["no message"])[-1]
            raise ViewerUnavailable(f"{what}: the rerun viewer exited ({reason.strip()[:200]})")
        time.sleep(0.1)
    if proc.stderr is not None:
        proc.stderr.close()  # nobody reads it now: a full pipe must not block the viewer
        proc.stderr = None
    return proc


def check(spec: str) -> None:
    """``--rerun-live``: a mode or a viewer's address; a native viewer needs a display."""
    if spec not in MODES and not _ADDRESS.fullmatch(spec):
        raise GbtestError(
            f"--rerun-live: expected auto, viewer, web or a viewer's address "
            f"rerun+http://HOST:PORT/proxy, got {spec!r}"
        )
    if spec == "viewer" and not has_display():
        raise _no_display()


def _no_display() -> ViewerUnavailable:
    return ViewerUnavailable(
        "no display here (DISPLAY and WAYLAND_DISPLAY unset): the native rerun viewer "
        "cannot open; use the web viewer instead (gbtest view RUN --web, or "
        "gbtest run --rerun-live web)"
    )


def for_run(spec: str) -> Viewer:
    """What ``--rerun-live`` streams to: a viewer started for the run, or one open."""
    check(spec)
    return start(spec) if spec in MODES else Viewer(None, spec, owned=False)


def start(mode: str, files: list[Path] | None = None, web_port: int | None = None) -> Viewer:
    """A viewer: ``auto`` (native where there is a display, else web), ``viewer``, ``web``;
    on ``files`` (a run folder's recordings) or empty, for SDKs to stream into."""
    native = mode == "viewer" or (mode == "auto" and has_display())
    if mode == "viewer" and not has_display():
        raise _no_display()
    grpc = free_port()
    paths = [str(f) for f in files or []]
    url = f"rerun+http://127.0.0.1:{grpc}/proxy"
    if native:
        proc = _started([program(), "--port", str(grpc), *paths], "the native viewer")
        return Viewer(proc, url, owned=False)
    port = web_port if web_port is not None else free_port()
    args = [program(), "--serve-web", "--web-viewer-port", str(port), "--port", str(grpc), *paths]
    proc = _started(args, f"the web viewer on port {port}")
    return Viewer(proc, url, f"http://127.0.0.1:{port}/?url={quote(url, safe='')}")
