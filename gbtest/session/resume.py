"""What a run does with the results already in its folder (``--resume``), and where each
entry of summary.json goes.

A selected variant whose id has a final verdict there (pass, fail, xfail) is kept, not run
again; an error is run again. The earlier entries that this run does not select stay as they
were, after the run's own; an entry of a scenario that runs again under other settings (other
model, other seed: another id) gives way to the new one.

Positions are explicit: the files that did not load first (``first`` of them), then the
selected variants in the files' order, then the earlier entries left as they were.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from gbtest.schema import Entry
from gbtest.session.selection import Pick

FINAL = ("pass", "fail", "xfail")  # verdicts a resumed run keeps; an error runs again


@dataclass(frozen=True)
class Slot:
    """A selected variant at its position in the summary."""

    position: int
    pick: Pick


@dataclass(frozen=True)
class Kept(Slot):
    entry: Entry  # its earlier summary entry


@dataclass
class Plan:
    todo: list[Slot] = field(default_factory=list)  # to run, in the files' order
    kept: list[Kept] = field(default_factory=list)  # selected, with a result that stands
    left: list[tuple[int, Entry]] = field(default_factory=list)  # not selected

    def entries(self) -> list[tuple[int, Entry]]:
        """The earlier entries the summary keeps, at their positions."""
        return [(k.position, k.entry) for k in self.kept] + self.left


def plan(picks: Sequence[Pick], earlier: Sequence[Entry], first: int = 0) -> Plan:
    """Split the selected variants into those to run and those whose earlier result
    (``earlier``: summary entries, each with its ``id``) stands. Without earlier entries
    every variant runs."""
    by_id = {e["id"]: e for e in earlier}
    out = Plan()
    for k, pick in enumerate(picks, first):
        before = by_id.pop(pick.run_id, None)
        if before is None or before.get("verdict") not in FINAL:
            out.todo.append(Slot(k, pick))
        else:
            out.kept.append(Kept(k, pick, before))
    running = {s.pick.scenario.name for s in out.todo}
    rest = [e for e in by_id.values() if e.get("name") not in running]
    after = first + len(picks)
    out.left = [(after + j, e) for j, e in enumerate(rest)]
    return out
