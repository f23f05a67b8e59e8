"""Requirement ids on expectations: ``id = "REQ-..."`` in each expectation table, and
[expect.ids] for the expectations without a table; checked like every other field."""

from __future__ import annotations

from pathlib import Path

import pytest
from support import ROOT

from gbtest.errors import InputError
from gbtest.scenario.load import load_scenario

PAPER = (ROOT / "scenarios" / "paper_n12.toml").read_text()
JERK = "max_jerk = { max = 30.0, after = 3.0, before = 3.6 }"


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "req.toml"
    path.write_text(text)
    return path


def test_ids_reach_every_expectation(tmp_path: Path) -> None:
    text = PAPER.replace(JERK, JERK.replace("}", ', id = "REQ-JERK-1" }'))
    text = text.replace('to = "stuck"\n', 'to = "stuck"\nid = "REQ-A:2"\n')
    text = text.replace("max = 20.0e5\n", 'max = 20.0e5\nid = "SYS/REQ_17.3"\n')
    text += '\n[expect.ids]\ngear_sequence = "REQ-SEQ"\n'
    ex = load_scenario(_write(tmp_path, text)).expect
    assert ex.max_jerk is not None and ex.max_jerk.id == "REQ-JERK-1"
    assert [e.id for e in ex.events] == ["REQ-A:2", None]
    assert [lim.id for lim in ex.limits] == ["SYS/REQ_17.3"]
    assert ex.ids == {"gear_sequence": "REQ-SEQ"}


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t.replace("max = 20.0e5\n", "max = 20.0e5\nid = 42\n"),
         "expect.limit[0].id: expected a requirement id"),
        (lambda t: t.replace("max = 20.0e5\n", 'max = 20.0e5\nid = "REQ 1"\n'),
         "expect.limit[0].id: expected a requirement id"),
        (lambda t: t + '\n[expect.ids]\nno_tie_up = "REQ-1"\n',
         "expect.ids.no_tie_up: names no_tie_up, which [expect] does not give"),
        (lambda t: t + '\n[expect.ids]\nevent = "REQ-1"\n',
         "expect.ids.event: not an expectation without a table of its own"),
        (lambda t: t.replace(JERK, JERK.replace("}", ', id = "R-1" }'))
         + '\n[expect.ids]\nmax_jerk = "R-2"\n',
         "expect.ids.max_jerk: max_jerk has an id of its own"),
    ],
)  # fmt: skip
def test_a_wrong_id_is_one_clear_line(tmp_path: Path, edit: object, message: str) -> None:
    with pytest.raises(InputError) as err:
        load_scenario(_write(tmp_path, edit(PAPER)))  # type: ignore[operator]
    assert message in str(err.value), str(err.value)
