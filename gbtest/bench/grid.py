"""A generated grid at scale (figures, never asserted in tests): a sweep of 10^k variants run
end to end by ``gbtest run`` on a LocalCluster (or with -j), as a user starts it, for each
size asked, with the client's variants per second and its memory (``gbtest.bench.client``).

The grids are the first k axes of one sweep file (``sweeps/fill_grid_A.toml``: four axes of
ten values), so 1,000 and 10,000 variants are the same variants' kind and differ only in
number. Bounded means the client's memory beyond what loading the variants costs (the peak
less the resident size when the first result came) does not grow with the number of
variants; the inputs themselves (every variant's validated scenario, a few kB each) are held
by the client from the start and do.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

from gbtest.errors import GbtestError
from gbtest.report.entries import JOURNAL, iter_summary
from gbtest.scenario.sweep import values_of
from gbtest.schema import Json

MODES = {
    "cluster": lambda n: ["--cluster", "local", "--workers", str(n)],
    "processes": lambda n: ["-j", str(n)],
}


def grid_file(sweep: Path, variants: int, folder: Path) -> Path:
    """The sweep with only its first axes, as many as make ``variants``, written into
    ``folder`` (its scenario paths made absolute)."""
    text = sweep.read_text()
    m = tomllib.loads(text).get("matrix", {})
    params: dict[str, object] = m.get("parameters", {})
    sizes = [
        len(values_of(spec, str(sweep), f"matrix.parameters.{p}")) for p, spec in params.items()
    ]
    products = [math.prod(sizes[:k]) for k in range(1, len(sizes) + 1)]
    if variants not in products:
        raise GbtestError(f"--variants {variants}: {sweep}'s first axes make "
                          f"{', '.join(map(str, products))} variants")  # fmt: skip
    keep = products.index(variants) + 1
    lines = text.splitlines(keepends=True)
    for p in list(params)[keep:]:
        found = [ln for ln in lines if ln.startswith(f'"{p}" =')]
        if len(found) != 1:
            raise GbtestError(f"{sweep}: expected one line setting matrix.parameters.{p}")
        lines.remove(found[0])
    scen = [str((sweep.parent / s).resolve()) for s in m.get("scenarios", [])]
    at = [k for k, ln in enumerate(lines) if ln.startswith("scenarios =")]
    if len(at) != 1:
        raise GbtestError(f"{sweep}: expected one line scenarios = [...]")
    lines[at[0]] = f"scenarios = {json.dumps(scen)}\n"
    out = folder / f"{sweep.stem}_{variants}.toml"
    out.write_text("".join(lines))
    return out


def _run(grid: Path, out: Path, args: list[str], figures: Path) -> dict[str, float | None]:
    cmd = [sys.executable, "-m", "gbtest.bench.client", str(figures), "run", str(grid),
           "--out", str(out), "--trace-format", "npz", *args]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode not in (0, 1):  # 1: a variant failed its expectations, still a result
        last = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise GbtestError(f"bench grid: {grid.name} {' '.join(args)}: the run failed: {last}")
    got: dict[str, float | None] = json.loads(figures.read_text())
    return got


def bench_grid(sweep: Path, sizes: list[int], mode: str = "cluster", workers: int = 2) -> Json:
    """Each size of the grid run end to end; its variants per second and the client's peak
    resident size, the size when its first result came, and what the run added beyond it."""
    if mode not in MODES:
        raise GbtestError(f"--mode: expected one of {', '.join(MODES)}, got {mode!r}")
    res: Json = {"sweep": str(sweep), "mode": mode, "workers": workers}
    with tempfile.TemporaryDirectory(prefix="gbtest-grid-") as tmp:
        folder = Path(tmp)
        for n in sizes:
            grid = grid_file(sweep, n, folder)
            out = folder / f"run{n}"
            got = _run(grid, out, MODES[mode](workers), folder / f"client{n}.json")
            header, entries = iter_summary(out / "summary.json")
            ran = sum(1 for _ in entries)
            if ran != n:
                raise GbtestError(f"bench grid: {n} variants asked, summary.json has {ran}")
            wall, peak = float(got["wall_s"] or 0.0), float(got["peak_rss_kb"] or 0.0) / 1024
            first, first_s = got["rss_at_first_result_kb"], got["first_result_s"]
            res[f"{n}_wall_s"] = wall
            res[f"{n}_variants_per_s"] = n / wall
            if first_s is not None:
                res[f"{n}_running_variants_per_s"] = n / (wall - first_s)
                res[f"{n}_first_result_s"] = first_s  # loading, and a worker's first variant
            res[f"{n}_client_peak_rss_mb"] = peak
            if first is not None:
                res[f"{n}_client_rss_loaded_mb"] = first / 1024
                res[f"{n}_client_rss_added_mb"] = peak - first / 1024
            res[f"{n}_counts"] = ", ".join(f"{c} {v}" for v, c in header["counts"].items())
            res[f"{n}_journal_mb"] = (out / JOURNAL).stat().st_size / 2**20
            res[f"{n}_summary_mb"] = (out / "summary.json").stat().st_size / 2**20
            res[f"{n}_report_html_mb"] = (out / "report.html").stat().st_size / 2**20
            shutil.rmtree(out)  # the traces: ~75 kB a variant
    return res
