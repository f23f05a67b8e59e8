"""Errors that reach the user as one line: the file, the field and what was expected."""

from __future__ import annotations

from pathlib import Path


class GbtestError(Exception):
    """Base of every error the CLI turns into a one-line message and an exit code."""

    exit_code = 2

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message

    def __str__(self) -> str:
        return self.message


FIELD_CHARS = 120  # of a field path quoted back, at most
REASON_CHARS = 240  # of a reason (with the input it quotes), at most
MESSAGE_CHARS = 400  # of any line of an error the command line prints


def clipped(text: str, limit: int) -> str:
    """``text`` at most ``limit`` characters, its middle cut: a message quotes what the user
    wrote, and a megabyte of input must not become a megabyte of error."""
    if len(text) <= limit:
        return text
    head = (limit - 5) * 2 // 3
    return f"{text[:head]} ... {text[-(limit - 5 - head) :]}"


class InputError(GbtestError):
    """Bad input in a file: names the file, the field (element) and the reason, each
    clipped to a line's worth."""

    def __init__(self, file: str | Path | None, field: str, reason: str) -> None:
        self.file = str(file) if file is not None else "<input>"
        self.field = clipped(field, FIELD_CHARS)
        self.reason = clipped(reason, REASON_CHARS)
        field, reason = self.field, self.reason
        where = f"{self.file}: {field}" if field else self.file
        super().__init__(f"{where}: {reason}")


class SimulationError(GbtestError):
    """The model cannot be advanced (inconsistent modes, chattering, singular configuration)."""

    exit_code = 1


class InputErrors(InputError):
    """Every error found in one file, reported together: one line each."""

    def __init__(self, errors: list[InputError]) -> None:
        first = errors[0]
        super().__init__(first.file, first.field, first.reason)
        self.errors = errors
        self.message = "\n".join(str(e) for e in errors)
