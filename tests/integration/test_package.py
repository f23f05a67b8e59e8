"""gbtest as a package (issue 16, point 5): a wheel built from the checkout carries the data
folders (reference/ with the DBC and the golden traces, faults/, scenarios/, sweeps/);
installed into a fresh virtual environment, outside any checkout, ``gbtest init DIR`` makes a
project from them and ``gbtest run`` runs a packaged scenario there.

The environment is made with ``--system-site-packages`` (and, where the tests run in a virtual
environment, that environment's folders on its path), so that the dependencies come from the
environment the tests run in and the install downloads nothing (``--no-index``); the
checks below hold that the gbtest it imports is the wheel's, not the checkout's."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest
import setuptools
from support import ROOT

DATA = ("reference", "faults", "scenarios", "sweeps")  # setup.py's, and gbtest/paths.py's
DATA_SUFFIXES = {".toml", ".dbc", ".npz", ".json"}
BUILD_FILES = ("pyproject.toml", "setup.py", "README.md")
Done = subprocess.CompletedProcess[str]
SCENARIO = "scenarios/stall_test.toml"  # plant only, 3 s simulated: a run of about 3 s


def _offline_build() -> bool:
    """Whether this environment's setuptools can make a wheel by itself: with the `wheel`
    package, or from 70.1 on (bdist_wheel built in). Else pip builds it in an isolated
    environment with the build requirement of pyproject.toml, from the package index, as
    ``pip install -e .`` does."""
    major, minor = (int(x) for x in setuptools.__version__.split(".")[:2])
    return importlib.util.find_spec("wheel") is not None or (major, minor) >= (70, 1)


def _env() -> dict[str, str]:
    """The environment of the installed gbtest's commands: nothing that points at the
    checkout (PYTHONPATH) or at another data folder."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "GBTEST_REFERENCE", "GBTEST_FAULTS")}  # fmt: skip
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _run(args: list[str | Path], cwd: Path, timeout: float = 120) -> Done:
    return subprocess.run(list(map(str, args)), cwd=cwd, env=_env(), capture_output=True,
                          text=True, timeout=timeout, check=False)  # fmt: skip


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel, built from a copy of the checkout's package sources and data (the build
    leaves its build/ and egg-info beside the sources, not in the checkout)."""
    src, out = tmp_path_factory.mktemp("src"), tmp_path_factory.mktemp("wheel")
    for name in BUILD_FILES:
        shutil.copy2(ROOT / name, src / name)
    for name in ("gbtest", *DATA):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    isolation = ["--no-build-isolation"] if _offline_build() else []
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", *isolation, "-w", out, src]
    res = _run(cmd, cwd=out, timeout=300)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    (built,) = out.glob("gbtest-*.whl")
    return built


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh virtual environment with the wheel installed; its bin/ folder."""
    root = tmp_path_factory.mktemp("venv")
    venv.create(root, system_site_packages=True, with_pip=False)
    bin_dir = root / ("Scripts" if os.name == "nt" else "bin")
    python = bin_dir / "python"
    if sys.prefix != sys.base_prefix:
        # The tests run in a virtual environment of their own: the dependencies are in its
        # site-packages, which --system-site-packages does not reach (that is the base
        # interpreter's). Its folders go on the new environment's path after its own, as
        # plain folders: the .pth files there (the checkout's editable install) are not read.
        res = _run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                   cwd=root)  # fmt: skip
        assert res.returncode == 0, res.stderr
        outer = {sysconfig.get_path("purelib"), sysconfig.get_path("platlib")}
        Path(res.stdout.strip(), "outer-environment.pth").write_text("\n".join(sorted(outer)))
    pip = [sys.executable, "-m", "pip", "--python", python]  # this pip, into that environment
    res = _run([*pip, "install", "--no-index", "--quiet", wheel], cwd=root, timeout=300)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return bin_dir


def test_the_wheel_carries_the_data_folders(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "gbtest/_data/reference/gearbox.dbc" in names
    assert f"gbtest/_data/{SCENARIO}" in names
    faults = {p.name for p in (ROOT / "faults").glob("*.toml")}
    assert faults and {f"gbtest/_data/faults/{f}" for f in faults} <= names
    # every data file of the four folders, golden traces and sweeps included, nothing else
    for folder in DATA:
        here = {f"gbtest/_data/{p.relative_to(ROOT).as_posix()}"
                for p in (ROOT / folder).rglob("*") if p.suffix in DATA_SUFFIXES}  # fmt: skip
        there = {n for n in names if n.startswith(f"gbtest/_data/{folder}/")}
        assert here == there, (folder, sorted(here ^ there)[:10])
    # every module, those of namespace packages (no __init__.py) too
    modules = {p.relative_to(ROOT).as_posix() for p in (ROOT / "gbtest").rglob("*.py")}
    assert modules <= names, sorted(modules - names)[:10]
    assert not any(n.startswith(("tests/", "reports/", "benchmarks/")) for n in names)


def test_installed_wheel_makes_a_project_and_runs_a_packaged_scenario(
    installed: Path, tmp_path: Path
) -> None:
    gbtest, python = installed / "gbtest", installed / "python"
    outside = tmp_path / "elsewhere"  # no checkout, no project
    outside.mkdir()

    # the gbtest that runs is the wheel's, in the environment
    res = _run([python, "-c", "import gbtest; print(gbtest.__file__)"], cwd=outside)
    assert res.returncode == 0, res.stderr
    package = Path(res.stdout.strip()).parent
    assert package.is_relative_to(installed.parent), package
    assert not package.is_relative_to(ROOT), package

    # where there is no project, the packaged data still serves what needs no scenario ...
    res = _run([gbtest, "gearbox"], cwd=outside)
    assert res.returncode == 0 and "_data/reference/gearbox/zf5hp24.toml" in res.stdout, res
    res = _run([gbtest, "list", "--what", "faults"], cwd=outside)
    assert res.returncode == 0 and "open_circuit" in res.stdout, res
    # ... and a scenario path names a file here: none, and a hint at gbtest init
    res = _run([gbtest, "run", "scenarios/"], cwd=outside)
    assert res.returncode == 2, res
    assert "no such scenario file or folder" in res.stderr and "gbtest init DIR" in res.stderr

    project = outside / "project"
    res = _run([gbtest, "init", project], cwd=outside)
    assert res.returncode == 0, res.stderr
    assert "cd " in res.stdout and "gbtest run scenarios/" in res.stdout
    for name in (*DATA, "README.md"):
        assert (project / name).exists(), name
    assert (project / "reference" / "gearbox.dbc").is_file()
    assert "gbtest run scenarios/" in (project / "README.md").read_text()

    # a second init into the same folder is refused, in one line
    res = _run([gbtest, "init", project], cwd=outside)
    assert res.returncode == 2, res
    assert res.stderr.count("\n") == 1 and "not empty" in res.stderr and "--force" in res.stderr

    res = _run([gbtest, "run", SCENARIO, "--out", "out"], cwd=project)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    summary = json.loads((project / "out" / "summary.json").read_text())
    (entry,) = summary["scenarios"]
    assert entry["name"] == "stall_test" and entry["verdict"] == "pass", entry
    # the project's own reference data, picked up as ./reference
    assert Path(entry["network"]).is_relative_to(project / "reference"), entry["network"]

    # the wheel's pytest11 entry point: pytest in the project collects its scenarios
    res = _run([python, "-m", "pytest", "--collect-only", "-q", "scenarios/"], cwd=project)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert "scenarios/stall_test.toml::stall_test" in res.stdout.splitlines()


def test_init_help_has_an_example() -> None:
    from typer.testing import CliRunner

    from gbtest.cli import app

    res = CliRunner().invoke(app, ["init", "--help"], env={"COLUMNS": "400"})
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert "Example: gbtest init gearbox-tests && cd gearbox-tests && gbtest run scenarios/" in text
    assert "--force" in text and "reference/ and faults/" in text


def test_init_force_writes_into_a_folder_and_keeps_the_rest(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from gbtest.cli import app

    project = tmp_path / "project"
    (project / "scenarios").mkdir(parents=True)
    (project / "notes.txt").write_text("mine")
    (project / "scenarios" / "stall_test.toml").write_text("edited")
    res = CliRunner().invoke(app, ["init", str(project)])
    assert res.exit_code == 2 and "not empty" in res.stderr, res.output
    assert not (project / "reference").exists()  # refused: nothing written
    res = CliRunner().invoke(app, ["init", str(project), "--force"])
    assert res.exit_code == 0, res.output
    assert (project / "notes.txt").read_text() == "mine"
    shipped = (ROOT / SCENARIO).read_text()
    assert (project / SCENARIO).read_text() == shipped  # the starter's file replaces its name
    assert (project / "reference" / "gearbox.dbc").is_file()
    # a file where the folder should be: one line, exit 2
    res = CliRunner().invoke(app, ["init", str(project / "notes.txt")])
    assert res.exit_code == 2 and res.stderr.strip().endswith("not a folder"), res.output
