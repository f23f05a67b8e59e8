"""A rolling start of a plant, with the one-line errors a scenario gets for it (open loop
and closed loop alike): the state the drivetrain cannot take, the gear's elements that the
first commands leave open, the others that they apply besides."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

from gbtest.errors import InputError
from gbtest.faults.catalogue import FaultInstance
from gbtest.mechanics.initial import InitialState
from gbtest.plant.base import Plant

# faults that may leave a gear's element without pressure from the start, by design
_ACTING_ON_THE_GEAR = ("plant", "io")


def start(plant: Plant, state: InitialState, source: str) -> None:
    """Put the plant at the state's speeds (before the controller sees it)."""
    try:
        plant.start(state)
    except ValueError as exc:
        raise InputError(source, "initial", str(exc)) from None


def settle(
    plant: Plant,
    state: InitialState,
    faults: Sequence[FaultInstance],
    source: str,
    commands: Mapping[str, float] | None,
    by: str,
) -> None:
    """Settle the plant under the first commands (``by`` says whose, for the message)."""
    try:
        check = plant.settle(commands)
    except ValueError as exc:
        raise InputError(source, "initial", str(exc)) from None
    intended = any(f.active(0.0) and f.spec.acts in _ACTING_ON_THE_GEAR for f in faults)
    if check.open and not intended:
        raise InputError(
            source,
            "initial.gear",
            f"{by} leave {', '.join(check.open)} of gear {state.gear} without pressure: "
            "they do not hold the gear",
        )
    if check.extra and not intended:
        raise InputError(
            source,
            "initial.gear",
            f"{by} apply {', '.join(check.extra)} besides gear {state.gear}'s elements "
            "(a shift under way at t = 0 would tie the gearbox up)",
        )


def rolling(
    plant: Plant,
    state: InitialState,
    faults: Sequence[FaultInstance],
    source: str,
    first_commands: Callable[[], Mapping[str, float] | None],
    by: str,
) -> Mapping[str, float] | None:
    """start, the first commands to that state, settle; the commands."""
    start(plant, state, source)
    commands = first_commands()
    settle(plant, state, faults, source, commands, by)
    return commands
