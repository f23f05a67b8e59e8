"""Shared fixtures: the Modelica reference results where shared/ is present."""

from __future__ import annotations

from pathlib import Path

import pytest
from support import MSL_RESULTS


@pytest.fixture
def msl_results() -> Path:
    if not (MSL_RESULTS / "CoupledClutches.csv").is_file():
        pytest.skip(f"MSL reference results not found at {MSL_RESULTS} (shared/ is absent)")
    return MSL_RESULTS
