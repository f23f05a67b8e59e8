"""The results table of ``gbtest run``: a line per variant, held only while a run is small.

A run of more than ``MAX_ROWS`` variants lists the variants that did not pass (the first
``MAX_ROWS`` of them by position) and counts the rest: a sweep of 10,000 variants prints its
failures and a count, not 10,000 lines, and the client holds no line per variant.
"""

from __future__ import annotations

from dataclasses import dataclass

VERDICTS = ("pass", "fail", "xfail", "error")  # the order of the counts line
MAX_ROWS = 200


@dataclass(frozen=True)
class Row:
    """A line of the results table."""

    name: str
    verdict: str
    gears: str
    notes: str


class Rows:
    """The table's lines by position, and the count of every verdict."""

    def __init__(self, total: int) -> None:
        self.large = total > MAX_ROWS
        self._rows: dict[int, Row] = {}
        self.tally = dict.fromkeys(VERDICTS, 0)

    def put(self, position: int, row: Row) -> None:
        self.tally[row.verdict] = self.tally.get(row.verdict, 0) + 1
        if self.large and row.verdict == "pass":
            return
        self._rows[position] = row
        if self.large and len(self._rows) > MAX_ROWS:
            del self._rows[max(self._rows)]

    def listed(self) -> list[Row]:
        return [self._rows[k] for k in sorted(self._rows)]
