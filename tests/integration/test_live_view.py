"""The rerun viewer, live and afterwards: a run streams each scenario to a viewer as it
runs (read back from a headless rerun server that saves what it receives), the web viewer
is served and stopped, and ``gbtest view`` says why no window opens instead of exiting 0."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from support import ROOT, interruptible
from typer.testing import CliRunner

from gbtest.cli import app
from gbtest.report.rerun import read_scalars, read_text
from gbtest.session import viewer

pytestmark = [
    pytest.mark.skipif(shutil.which("rerun") is None, reason="the rerun viewer (rerun-sdk)"),
    pytest.mark.filterwarnings("ignore:RRD file has no footer"),  # a server's saved stream
]
CLOSED = str(ROOT / "scenarios" / "paper_n12_closed_loop.toml")
STALL = str(ROOT / "scenarios" / "stall_test.toml")


def _listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


class Server:
    """A headless rerun server that saves every message it receives, as a viewer would
    show them."""

    def __init__(self, saved: Path) -> None:
        self.port, self.saved = viewer.free_port(), saved
        self.url = f"rerun+http://127.0.0.1:{self.port}/proxy"
        self.proc = subprocess.Popen(
            [viewer.program(), "--serve-grpc", "--port", str(self.port), "--save", str(saved)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=interruptible,
        )  # fmt: skip
        deadline = time.monotonic() + 60
        while not _listening(self.port):
            assert time.monotonic() < deadline and self.proc.poll() is None, "no rerun server"
            time.sleep(0.1)

    def received(self) -> Path:
        """Stopped (it writes the rest of what it received), the file it saved."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            self.proc.wait(timeout=120)
        return self.saved


@pytest.fixture
def server(tmp_path: Path) -> Iterator[Server]:
    srv = Server(tmp_path / "received.rrd")
    try:
        yield srv
    finally:
        if srv.proc.poll() is None:
            srv.proc.kill()
            srv.proc.wait()


def test_a_run_streams_each_scenario_to_the_viewer_as_it_runs(
    server: Server, tmp_path: Path
) -> None:
    url = server.url
    out = tmp_path / "run"
    # the acausal reference: a closed loop of seconds in lock-step (the causal one runs its
    # 6 s in a tenth of a second, inside one update interval)
    res = CliRunner().invoke(app, ["run", CLOSED, STALL, "--model", "acausal", "--rerun-live",
                                   url, "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert f"streaming to the rerun viewer {url}" in res.stderr
    saved = server.received()
    # one recording per scenario, named after the run and the scenario; what the viewer
    # received is what the recording files hold, signal by signal
    for name in ("paper_n12_closed_loop", "stall_test"):
        live = read_scalars(saved, recording=f"run/{name}")
        written = read_scalars(out / "rerun" / f"{name}.rrd")
        assert live.keys() == written.keys() and "/speed/engine" in live, name
        for entity, (t, v) in written.items():
            np.testing.assert_array_equal(live[entity][0], t, err_msg=f"{name} {entity}")
            np.testing.assert_array_equal(live[entity][1], v, err_msg=f"{name} {entity}")
    # the closed loop's pressures came in pieces while it ran, not in one at its end
    reader = rr.chunk.RrdReader(str(saved))
    (closed,) = [s for s in reader.recordings() if s.recording_id == "run/paper_n12_closed_loop"]
    stream = reader.stream(store=closed)
    pieces = [ch for ch in stream.filter(content="/pressure/A") if not ch.is_static]
    assert len(pieces) >= 2
    events = read_text(saved, "/events", recording="run/paper_n12_closed_loop")
    assert any("shift 1->2 commanded" in line for line in events)


def test_the_web_viewer_is_served_while_it_lasts_and_stopped() -> None:
    shown = viewer.start("web")
    try:
        assert shown.page is not None and shown.page.startswith("http://127.0.0.1:")
        assert "?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A" in shown.page
        with urllib.request.urlopen(shown.page.split("?")[0], timeout=60) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
    finally:
        shown.stop()
    port = int(shown.page.split(":")[2].split("/")[0])
    assert not _listening(port)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("view") / "run"
    res = CliRunner().invoke(app, ["run", STALL, "--rerun", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def test_view_without_a_display_says_so_and_names_the_web_viewer(recorded: Path) -> None:
    gone = {"DISPLAY": None, "WAYLAND_DISPLAY": None, "WAYLAND_SOCKET": None}
    res = CliRunner().invoke(app, ["view", str(recorded)], env=gone)
    assert res.exit_code == 3, res.output
    assert "no display here" in res.stderr and "gbtest view RUN --web" in res.stderr
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.output


def test_view_reports_the_viewers_own_failure_instead_of_success(recorded: Path) -> None:
    """A display named but not there (an ssh session's stale DISPLAY): the viewer exits,
    and gbtest says why, with exit code 3."""
    res = CliRunner().invoke(app, ["view", str(recorded)], env={"DISPLAY": ":97"})
    assert res.exit_code == 3, res.output
    assert "the rerun viewer exited" in res.stderr and "X server" in res.stderr


def test_view_web_serves_the_recordings_until_interrupted(recorded: Path) -> None:
    port = viewer.free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "gbtest", "view", str(recorded), "--web",
                             "--web-port", str(port)], stdout=subprocess.PIPE, text=True,
                            env=env, preexec_fn=interruptible)  # fmt: skip
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert f"serving 1 recording(s) to the web viewer at http://127.0.0.1:{port}/" in line
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=60) as page:
            assert page.status == 200
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 0
    assert not _listening(port)


def test_a_real_time_run_streams_in_the_slack_before_its_deadlines(
    server: Server, tmp_path: Path
) -> None:
    """Paced to the wall clock, the rows go out in small pieces while the loop waits for its
    next 1 ms deadline (a whole update takes about 12 ms): many pieces, the same data."""
    url = server.url
    out = tmp_path / "rt"
    res = CliRunner().invoke(app, ["run", CLOSED, "--realtime", "--rerun-live", url,
                                   "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    saved = server.received()
    live = read_scalars(saved, recording="rt/paper_n12_closed_loop")
    written = read_scalars(out / "rerun" / "paper_n12_closed_loop.rrd")
    assert live.keys() == written.keys()
    for entity, (t, v) in written.items():
        np.testing.assert_array_equal(live[entity][0], t, err_msg=entity)
        np.testing.assert_array_equal(live[entity][1], v, err_msg=entity)
    reader = rr.chunk.RrdReader(str(saved))
    (store,) = reader.recordings()
    pieces = [c for c in reader.stream(store=store).filter(content="/pressure/A")
              if not c.is_static]  # fmt: skip
    assert len(pieces) >= 5, len(pieces)
