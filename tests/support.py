"""Where the tests find the checkout's data: the reference parameters and the shared
validation results (imported by test modules; pytest puts tests/ on the path)."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "reference"
MSL_RESULTS = ROOT.parent / "shared" / "validation" / "msl"
