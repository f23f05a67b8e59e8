"""Reading a run folder's entries back one at a time: summary.json (as ``SummaryWriter``
writes it, one entry per line inside its ``scenarios`` list) and the journal results.jsonl.
Whatever reads a run's results (report.html, --resume, --lf) goes through here, so that a
run of 10,000 variants is never held whole."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

from gbtest.errors import InputError
from gbtest.schema import Entry

JOURNAL = "results.jsonl"
SCENARIOS_LINE = '  "scenarios": [\n'  # where summary.json's entries begin, one per line


def iter_summary(path: Path) -> tuple[Entry, Iterator[Entry]]:
    """summary.json's header (everything but ``scenarios``) and its entries one at a time,
    in their order: a summary written as ``SummaryWriter`` writes it is read line by line,
    any other one whole. Raises InputError if it is not a gbtest summary."""
    with path.open(encoding="utf-8") as f:
        head: list[str] = []
        for line in f:
            if line == SCENARIOS_LINE:
                break
            head.append(line)
        else:
            return _whole(path)
        if not _one_a_line(f.readline()):  # the same JSON indented throughout
            return _whole(path)
        try:
            header = json.loads("".join(head) + '  "scenarios": []\n}')
        except ValueError:
            return _whole(path)
    if not isinstance(header, dict):
        raise InputError(str(path), "", "not a gbtest summary")
    header.pop("scenarios")
    return header, _entries_after(path, len("".join(head).encode()) + len(SCENARIOS_LINE))


def _one_a_line(first: str) -> bool:
    """Whether the line after ``scenarios`` opens is a whole entry (or the list's end)."""
    line = first.strip().rstrip(",")
    if line == "]":
        return True
    try:
        return isinstance(json.loads(line), dict)
    except ValueError:
        return False


def _whole(path: Path) -> tuple[Entry, Iterator[Entry]]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        entries = doc.pop("scenarios")
    except (ValueError, KeyError, TypeError, AttributeError):
        raise InputError(str(path), "", "not a gbtest summary") from None
    if not isinstance(entries, list):
        raise InputError(str(path), "scenarios", "expected a list of entries")
    return doc, iter(entries)


def _entries_after(path: Path, offset: int) -> Iterator[Entry]:
    with path.open("rb") as f:
        f.seek(offset)
        for raw in f:
            line = raw.strip().rstrip(b",")
            if line in (b"]", b"]}", b"}", b""):
                if line == b"]":
                    return
                continue
            try:
                yield json.loads(line)
            except ValueError:
                raise InputError(str(path), "scenarios", "a line is not an entry") from None


def iter_journal(out: Path) -> Iterator[tuple[int | None, Entry]]:
    """(position, entry) of each whole line of the journal, in the order they finished; a
    line a kill cut short is passed over."""
    journal = out / JOURNAL
    if not journal.is_file():
        return
    with journal.open(encoding="utf-8") as f:
        for line in f:
            try:
                rec = json.loads(line)
                e, pos = rec["entry"], rec.get("position")
            except (ValueError, KeyError, TypeError):
                continue  # the line a kill cut short
            if isinstance(e, dict) and e.get("id"):
                yield (pos if isinstance(pos, int) else None), e
