"""Shared test helpers: where the reference data and the shared validation results are."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "reference"
MSL_RESULTS = ROOT.parent / "shared" / "validation" / "msl"


@pytest.fixture
def msl_results() -> Path:
    if not (MSL_RESULTS / "CoupledClutches.csv").is_file():
        pytest.skip(f"MSL reference results not found at {MSL_RESULTS} (shared/ is absent)")
    return MSL_RESULTS
