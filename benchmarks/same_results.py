"""Before and after a change that must not change behaviour:
`python benchmarks/same_results.py RUN_A RUN_B` compares two run folders' summary.json
scenario by scenario (verdicts, failures, gear sequences, emergency entries, mode events,
every shift KPI, golden deviations and each trace's SHA-256) and prints each difference, or
that there is none; exit 1 on a difference. What only says where and how long a run ran
(ids, wall times, workers, file paths) is left out, as are fields only one side has unless
``--strict``."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

WHERE = {"id", "wall_s", "run", "trace", "can_log", "file", "network", "realtime"}


def _entries(run: Path) -> dict[str, dict[str, object]]:
    doc = json.loads((run / "summary.json").read_text())
    return {e["name"]: e for e in doc["scenarios"]}


def _diff(a: object, b: object, path: str, out: list[str], strict: bool) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k in WHERE:
                continue
            if k not in a or k not in b:
                if strict:
                    out.append(f"{path}.{k}: only in {'B' if k not in a else 'A'}")
                continue
            _diff(a[k], b[k], f"{path}.{k}", out, strict)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{path}: {len(a)} items against {len(b)}")
        for i, (x, y) in enumerate(zip(a, b, strict=False)):
            _diff(x, y, f"{path}[{i}]", out, strict)
    elif isinstance(a, float) and isinstance(b, float):
        if not (a == b or (math.isnan(a) and math.isnan(b))):
            out.append(
                f"{path}: {a!r} against {b!r} ({abs(a - b) / max(abs(a), 1e-300):.2g} relative)"
            )
    elif a != b:
        out.append(f"{path}: {a!r} against {b!r}")


def main(argv: list[str]) -> int:
    strict = "--strict" in argv
    runs = [Path(a) for a in argv if a != "--strict"]
    if len(runs) != 2:
        print(__doc__)
        return 2
    a, b = (_entries(r) for r in runs)
    out: list[str] = [f"{n}: only in {'B' if n not in b else 'A'}" for n in sorted(set(a) ^ set(b))]
    for name in sorted(set(a) & set(b)):
        _diff(a[name], b[name], name, out, strict)
    print("\n".join(out) if out else f"the same: {len(set(a) & set(b))} scenarios, traces included")
    return 1 if out else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
