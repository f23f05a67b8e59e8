"""Sweeps past one machine, for real: a worker killed mid-sweep (its variants run again on
another), and a Dask scheduler with two workers on another host, a network namespace
joined to this one by a veth pair: the same results as a run in this process."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from support import ROOT
from typer.testing import CliRunner

from gbtest.cli import app

pytest.importorskip("distributed")

MANOEUVRES = ROOT / "sweeps" / "manoeuvres"
MATRIX = f"""
[matrix]
name = "hosts"
scenarios = ["{MANOEUVRES / "launch_1_2.toml"}"]

[matrix.parameters]
"initial.oil_temp_c" = [-10.0, 20.0, 80.0]

[[matrix.fault]]
fault = "none"

[[matrix.fault]]
fault = "sensor.noise"
target = "TurbineSpeed"
sigma = 40.0
start = 1.0
"""


def _digests(out: Path) -> dict[str, tuple[str, str]]:
    entries = json.loads((out / "summary.json").read_text())["scenarios"]
    return {e["id"]: (e["verdict"], e["trace_sha256"]) for e in entries}


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, tuple[str, str]]]:
    folder = tmp_path_factory.mktemp("hosts")
    sweep = folder / "m.toml"
    sweep.write_text(MATRIX)
    res = CliRunner().invoke(app, ["run", str(sweep), "--out", str(folder / "serial")])
    assert res.exit_code in (0, 1), res.output
    found = _digests(folder / "serial")
    assert len(found) == 6
    return sweep, found


def test_a_worker_killed_mid_sweep_has_its_variants_run_again_elsewhere(
    reference: tuple[Path, dict[str, tuple[str, str]]], tmp_path: Path
) -> None:
    from distributed import Client, LocalCluster

    sweep, expected = reference
    out = tmp_path / "r"
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                      dashboard_address=":0") as cluster, Client(cluster) as client:  # fmt: skip
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        proc = subprocess.Popen(
            [sys.executable, "-m", "gbtest", "run", str(sweep), "--cluster",
             cluster.scheduler_address, "--out", str(out)],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        # wait until both workers have a variant under way, then kill one of them outright
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            busy = [w for w, tasks in client.processing().items() if tasks]
            if len(busy) == 2:
                break
            time.sleep(0.05)
        assert len(busy) == 2, "the sweep never ran on both workers"
        victim = client.run(os.getpid, workers=[busy[0]])[busy[0]]
        os.kill(victim, signal.SIGKILL)
        _, err = proc.communicate(timeout=600)
    assert proc.returncode in (0, 1), err
    assert _digests(out) == expected  # every variant, as run in one process
    workers = {
        e["run"]["worker"] for e in json.loads((out / "summary.json").read_text())["scenarios"]
    }
    assert not any(w.endswith(f":{victim}") for w in workers)  # none came from the dead one


NETNS = "gbt" + uuid.uuid4().hex[:8]
HOST_IP, REMOTE_IP = "10.213.7.1", "10.213.7.2"


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)


@pytest.fixture
def remote_host() -> Iterator[str]:
    """A second host: a network namespace joined to this one by a veth pair, with addresses
    of this test's own (torn down after)."""
    if shutil.which("ip") is None:
        pytest.skip("no ip command (iproute2): cannot make a network namespace")
    made = _ip("netns", "add", NETNS)
    if made.returncode != 0:
        pytest.skip(f"cannot make a network namespace here: {made.stderr.strip()}")
    host_end, remote_end = f"{NETNS}h", f"{NETNS}r"
    try:
        for args in (
            ("link", "add", host_end, "type", "veth", "peer", "name", remote_end),
            ("link", "set", remote_end, "netns", NETNS),
            ("addr", "add", f"{HOST_IP}/30", "dev", host_end),
            ("link", "set", host_end, "up"),
            ("netns", "exec", NETNS, "ip", "addr", "add", f"{REMOTE_IP}/30", "dev", remote_end),
            ("netns", "exec", NETNS, "ip", "link", "set", remote_end, "up"),
            ("netns", "exec", NETNS, "ip", "link", "set", "lo", "up"),
        ):
            done = _ip(*args)
            if done.returncode != 0:
                pytest.skip(f"cannot join the namespace by a veth pair: ip {' '.join(args)}: "
                            f"{done.stderr.strip()}")  # fmt: skip
        yield NETNS
    finally:
        _ip("link", "del", host_end)
        _ip("netns", "del", NETNS)


def _in_namespace(ns: str, *args: str) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    command = ["ip", "netns", "exec", ns, sys.executable, "-m", *args]
    return subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, text=True)  # fmt: skip


def test_a_scheduler_and_two_workers_on_another_host_give_the_same_results(
    reference: tuple[Path, dict[str, tuple[str, str]]], remote_host: str, tmp_path: Path
) -> None:
    sweep, expected = reference
    address = f"tcp://{REMOTE_IP}:8786"
    procs = [_in_namespace(remote_host, "distributed.cli.dask_scheduler", "--host", REMOTE_IP,
                           "--port", "8786", "--dashboard-address", ":0")]  # fmt: skip
    try:
        time.sleep(2.0)
        for k in range(2):
            procs.append(_in_namespace(remote_host, "distributed.cli.dask_worker", address,
                                       "--nthreads", "1", "--name", f"remote{k}",
                                       "--no-dashboard"))  # fmt: skip
        out = tmp_path / "remote"
        res = CliRunner().invoke(app, ["run", str(sweep), "--cluster", address, "--out", str(out)])
        assert res.exit_code in (0, 1), res.output
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    assert _digests(out) == expected
    entries = json.loads((out / "summary.json").read_text())["scenarios"]
    assert len({e["run"]["worker"] for e in entries}) == 2  # both remote workers ran some
    for e in entries:  # the files came back over the network, into the run folder
        assert (out / e["trace"]).is_file()
