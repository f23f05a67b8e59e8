"""What identification reads of ``reference/identify.toml``: the signals and their
uncertainties, the fit's settings, how a CAN log maps to signals, the synthetic truth."""

from __future__ import annotations

import tomllib
from functools import cache
from typing import Any

from gbtest.paths import reference_file


@cache
def settings() -> dict[str, Any]:
    with reference_file("identify.toml").open("rb") as f:
        return tomllib.load(f)


def can_table() -> dict[str, dict[str, object]]:
    """``[can]``: DBC frame.signal -> {signal, scale, input}."""
    return dict(settings()["can"])
