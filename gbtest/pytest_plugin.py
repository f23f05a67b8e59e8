"""pytest's face of gbtest: scenario and sweep files as test items.

``pytest scenarios/`` collects each scenario file as a pytest file and each of its variants
(one; a sweep's, one per combination) as an item named after the scenario, and runs it
through the code ``gbtest run`` runs a variant with (``session.variant.run_task``): the same
parse, plant, controller, scoring and verdict. So pytest's own habits apply: ``-k`` over
names, tags and ids, ``-m`` over tags (each tag is a marker), ``--lf``, ``-x``,
``--durations``, pytest-xdist's ``-n``, ``--junitxml`` (each item's id, file, model, seed,
verdict and requirement ids as properties) and any HTML reporter. A failed scenario's
failure text is its failure reasons, one per line, without a traceback; an expected failure
(the scenario's ``xfail``) is reported as pytest's xfailed.

Only what the command line names is collected (``pytest scenarios/``, a file, or pytest run
inside a folder of scenarios): a project's own ``testpaths`` run never picks up TOML files.
``--gbtest-out DIR`` writes the traces and CAN logs there, and (without ``-n``) summary.json
and report.html at the end, as ``gbtest run --out DIR`` would.
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from gbtest.errors import GbtestError
from gbtest.paths import is_dir
from gbtest.plant.models import MODELS
from gbtest.report.html import build_html
from gbtest.report.summary import SummaryWriter
from gbtest.run.runner import LoopChoice, ScenarioResult
from gbtest.scoring.results import requirement_verdicts
from gbtest.session.matrix import Variant, load_variants
from gbtest.session.variant import RunOptions, Task, how, run_task

_RESULTS = pytest.StashKey[list[tuple[int, ScenarioResult]]]()
_OPTIONS = pytest.StashKey[RunOptions]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("gbtest", "gbtest scenarios (scenario and sweep TOML files)")
    group.addoption("--gbtest-model", choices=MODELS, default=None,
                    help="plant model of the plant scenarios (default: each file's)")  # fmt: skip
    group.addoption("--gbtest-seed", type=int, default=None, help="seed of the scenarios")
    group.addoption("--gbtest-out", type=Path, default=None,
                    help="run folder: traces, CAN logs, summary.json, report.html")  # fmt: skip
    group.addoption("--gbtest-against", type=Path, default=None,
                    help="golden folder (reference/golden): a run off its tube fails")  # fmt: skip


def pytest_configure(config: pytest.Config) -> None:
    against = config.getoption("--gbtest-against", None)
    if against is not None and not is_dir(against):
        raise pytest.UsageError(f"--gbtest-against: no folder {against}")
    config.stash[_RESULTS] = []
    config.stash[_OPTIONS] = RunOptions(
        LoopChoice(None, None, False, config.getoption("--gbtest-seed", None)),
        model=config.getoption("--gbtest-model", None),
        out=config.getoption("--gbtest-out", None),
        against=(against, 0.3, 0.01, False) if against is not None else None,
    )


def pytest_collect_file(file_path: Path, parent: pytest.Collector) -> pytest.File | None:
    if file_path.suffix != ".toml" or not _named(parent.config, file_path):
        return None
    if not _scenario_file(file_path):
        return None
    return ScenarioFile.from_parent(parent, path=file_path)


def _named(config: pytest.Config, path: Path) -> bool:
    """Whether the command line named the file or a folder above it (or pytest runs in such
    a folder): a configuration's ``testpaths`` are the project's own tests, not scenarios."""
    if config.args_source == pytest.Config.ArgsSource.TESTPATHS:
        return False
    here = path.resolve()
    roots = [Path(a.split("::")[0]).resolve() for a in config.args] or [Path.cwd()]
    return any(here == r or r in here.parents for r in roots)


def _scenario_file(path: Path) -> bool:
    """A scenario ([scenario]) or sweep ([matrix]) file; one that does not parse is collected
    too, so its error is reported rather than the file passed over."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return True
    return "scenario" in data or "matrix" in data


class ScenarioFile(pytest.File):
    """A scenario or sweep file: its variants."""

    def collect(self) -> Iterator[ScenarioItem]:
        try:
            variants, _ = load_variants(self.path)
        except GbtestError as exc:
            raise self.CollectError(str(exc)) from None
        for position, v in enumerate(variants):
            yield ScenarioItem.from_parent(self, name=v.scenario.name, variant=v,
                                           position=position)  # fmt: skip


class ScenarioFailed(Exception):
    """A scenario's failure reasons (or the error it broke off with), shown as they are."""


class ScenarioItem(pytest.Item):
    """One variant, run as ``gbtest run`` runs it."""

    def __init__(self, *, variant: Variant, position: int, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.variant, self.position = variant, position
        sc = variant.scenario
        options = self.config.stash[_OPTIONS]
        self.run_id = sc.run_id(options.loop.seed, *how(sc, options))
        for tag in sc.tags:
            self.config.addinivalue_line("markers", f"{tag}: a gbtest scenario tag")
            self.add_marker(tag)
        self.extra_keyword_matches.add(self.run_id)  # -k ID, as gbtest run -k takes it

    def runtest(self) -> None:
        sc = self.variant.scenario
        task = Task(self.position, self.variant.doc, sc.file, sc.name, sc.variant, self.run_id,
                    self.config.stash[_OPTIONS])  # fmt: skip
        outcome = run_task(task)
        self.user_properties += [("id", self.run_id), ("file", sc.file)]
        if outcome.error is not None:
            self.user_properties.append(("verdict", "error"))
            raise ScenarioFailed(str(outcome.error))
        r: ScenarioResult = outcome.result
        self.user_properties += [("model", r.model), ("seed", r.seed), ("verdict", r.verdict)]
        # the requirements its checks trace to, as gbtest run's junit.xml names them
        verdicts = requirement_verdicts(c.to_json() for c in r.checks)
        if verdicts:
            self.user_properties.append(("requirements", ", ".join(verdicts)))
            self.user_properties += [(f"requirement {req}", "pass" if ok else "fail")
                                     for req, ok in verdicts.items()]  # fmt: skip
        self.config.stash[_RESULTS].append((self.nodeid_position, r))
        if r.verdict == "xfail":
            pytest.xfail("; ".join(r.failures) or (sc.xfail or ""))
        if r.verdict != "pass":
            raise ScenarioFailed("\n".join(r.failures))

    @property
    def nodeid_position(self) -> int:
        """Its place among the items of the session, for the summary's order."""
        items = self.session.items
        return items.index(self) if self in items else len(items)

    def repr_failure(
        self, excinfo: pytest.ExceptionInfo[BaseException], style: Any = None
    ) -> str | Any:
        if isinstance(excinfo.value, ScenarioFailed):
            return str(excinfo.value)
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self) -> tuple[Path, int | None, str]:
        return self.path, None, f"gbtest scenario {self.name} (id {self.run_id})"


def pytest_sessionfinish(session: pytest.Session) -> None:
    """With --gbtest-out, summary.json and report.html of what ran here (a pytest-xdist
    worker's share would overwrite the others': with -n only the traces are written)."""
    config = session.config
    out = config.stash[_OPTIONS].out
    results = config.stash.get(_RESULTS, [])
    if out is None or not results or hasattr(config, "workerinput"):
        return
    writer = SummaryWriter(out)
    for position, r in results:
        writer.add(r, position)
    writer.close()
    build_html(out, writer.plots)
