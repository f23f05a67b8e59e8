"""gbtest command line: parse, call, print, exit codes (0 pass, 1 fail, 2 bad input, 3 infra)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

from gbtest.errors import GbtestError

app = typer.Typer(
    help="gbtest: hardware-in-the-loop verification suite for automatic-gearbox controllers.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

T = TypeVar("T")


@app.callback()
def _root() -> None:
    """gbtest: hardware-in-the-loop verification suite for automatic-gearbox controllers.

    Exit codes: 0 all passed, 1 a scenario failed, 2 bad usage or bad input,
    3 infrastructure (bus not available, hardware not answering).
    """


def _guarded(fn: Callable[[], T]) -> T:
    """Run fn; turn a gbtest error into one line on stderr and its exit code."""
    try:
        return fn()
    except GbtestError as exc:
        typer.echo(f"gbtest: error: {exc}", err=True)
        raise typer.Exit(exc.exit_code) from None


@app.command()
def gearbox(
    file: Annotated[
        Path | None,
        typer.Argument(help="Gearbox network file (default: reference/gearbox/zf5hp24.toml)."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """Print each gear's engaged elements, ratio and open-element slips, from the topology."""
    from gbtest.mechanics.gearbox import gearbox_of
    from gbtest.mechanics.loader import load_network
    from gbtest.paths import default_gearbox

    def run() -> None:
        path = file if file is not None else default_gearbox()
        gb = gearbox_of(load_network(path))
        gears: dict[str, Any] = {
            name: {"elements": k.elements, "ratio": k.ratio, "slip": k.slip}
            for name, k in gb.kinematics.items()
        }
        if as_json:
            typer.echo(json.dumps({"file": str(path), "gears": gears}, indent=2))
            return
        typer.echo(f"{path}: input {gb.input}, output {gb.output}")
        typer.echo("slip = w_b - w_a of each open element per unit input speed")
        typer.echo(f"{'gear':<5} {'elements':<10} {'ratio':>9}  slip")
        for name, g in gears.items():
            ratio = "neutral" if g["ratio"] is None else f"{g['ratio']:.4f}"
            slips = "  ".join(f"{e} {v:+.4f}" for e, v in g["slip"].items())
            typer.echo(f"{name:<5} {'+'.join(g['elements']):<10} {ratio:>9}  {slips}")

    _guarded(run)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
