"""Selection expressions, as pytest's ``-k`` and ``-m`` take them: names joined by ``and``,
``or`` and ``not``, with parentheses; what a name matches is the caller's (a scenario's
name, tags or id for ``-k``; one of its tags for ``-m``).

    paper and not closed-loop
    (upshift or downshift) and not fault
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

from gbtest.errors import GbtestError

Matcher = Callable[[str], bool]  # does this name match the item?
TOKEN = re.compile(r"\s*(\(|\)|[^\s()]+)")
WORDS = ("and", "or", "not")


@dataclass(frozen=True)
class Expression:
    """A parsed expression; ``matches(matcher)`` evaluates it for one item."""

    text: str
    tree: tuple[object, ...]

    def matches(self, matcher: Matcher) -> bool:
        return _evaluate(self.tree, matcher)


def parse(text: str, option: str) -> Expression:
    """The expression of an option (``-k``, ``-m``); a malformed one is a one-line error
    naming the option, what it was given and what was expected where."""
    tokens = [m.group(1) for m in TOKEN.finditer(text)]
    if not tokens:
        raise GbtestError(f"{option} {text!r}: expected a name, or names joined by and/or/not")
    parser = _Parser(tokens, option, text)
    tree = parser.disjunction()
    if parser.pos < len(tokens):
        got = tokens[parser.pos]
        raise GbtestError(f"{option} {text!r}: expected and, or or the end before {got!r}")
    return Expression(text, tree)


class _Parser:
    def __init__(self, tokens: list[str], option: str, text: str) -> None:
        self.tokens, self.pos, self.option, self.text = tokens, 0, option, text

    def _peek(self) -> str | None:
        return self.tokens[self.pos] if self.pos < len(self.tokens) else None

    def _fail(self, what: str) -> GbtestError:
        here = self._peek()
        at = f"at {here!r}" if here is not None else "at the end"
        return GbtestError(f"{self.option} {self.text!r}: expected {what} {at}")

    def disjunction(self) -> tuple[object, ...]:
        return self._joined("or", self.conjunction)

    def conjunction(self) -> tuple[object, ...]:
        return self._joined("and", self.negation)

    def _joined(self, word: str, part: Callable[[], tuple[object, ...]]) -> tuple[object, ...]:
        """Parts joined by ``word``: one part alone, or (word, part, part, ...)."""
        terms = [part()]
        while self._peek() == word:
            self.pos += 1
            terms.append(part())
        return (word, *terms) if len(terms) > 1 else terms[0]

    def negation(self) -> tuple[object, ...]:
        tok = self._peek()
        if tok == "not":
            self.pos += 1
            return ("not", self.negation())
        if tok == "(":
            self.pos += 1
            inner = self.disjunction()
            if self._peek() != ")":
                raise self._fail("')'")
            self.pos += 1
            return inner
        if tok is None or tok in WORDS or tok == ")":
            raise self._fail("a name")
        self.pos += 1
        return ("name", tok)


def _evaluate(tree: tuple[object, ...], matcher: Matcher) -> bool:
    op = tree[0]
    if op == "name":
        return matcher(str(tree[1]))
    if op == "not":
        return not _evaluate(tree[1], matcher)  # type: ignore[arg-type]
    parts = (_evaluate(t, matcher) for t in tree[1:])  # type: ignore[arg-type]
    return all(parts) if op == "and" else any(parts)
