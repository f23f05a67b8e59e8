"""The signals of a run that golden traces keep and score and that report.html plots, from
its gearbox: the line pressure and each cylinder's pressure (the circuit's order), the
elements that shift (the network's shift table) or couple shafts (its clutches: the lock-up
clutch), and the engine, gearbox input and output speeds (the network's ``[gearbox]``).
Scored are the pressures of the line and of the cylinders of the gearbox's shift elements, not
those of the other cylinders (the lock-up clutch's).

A run folder records the file each scenario ran on (``network`` in its summary entry), so a
folder reopened or two folders compared take that gearbox's signals; where it is not recorded
or no longer there, the reference circuit's."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import cache
from pathlib import Path

from gbtest.hydraulics.circuit import load_circuit
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.loader import load_network
from gbtest.paths import is_file, reference_file
from gbtest.scenario.model import DEFAULT_CIRCUIT, Scenario

ENGINE_SPEED = "w/engine"
VEHICLE = ("a/vehicle", "gear/actual")  # besides pressures and speeds, what a golden keeps


@dataclass(frozen=True)
class SignalSets:
    pressures: tuple[str, ...]  # the line's, then every cylinder's
    scored_pressures: tuple[str, ...]  # the line's and the shift elements' cylinders'
    speeds: tuple[str, ...]  # engine, gearbox input, gearbox output
    elements: tuple[str, ...]  # the shift elements and the clutches

    @property
    def kept(self) -> tuple[str, ...]:
        """What a golden trace keeps."""
        return (*self.pressures, *self.speeds, *VEHICLE)

    @property
    def scored(self) -> tuple[str, ...]:
        """What a run is scored by against its golden trace: the line, the shift elements'
        pressures, the engine and output speeds."""
        return (*self.scored_pressures, self.speeds[0], self.speeds[-1])


@cache
def network_sets(network_file: str | Path) -> SignalSets:
    """The signal sets of a drivetrain alone (no pressures): its gearbox's speeds and the
    elements that shift or couple shafts (the shift table's and the clutches, as the lock-up
    clutch), in the network's order."""
    net = load_network(network_file)
    gb = gearbox_of(net)
    shifting = {net.element(e).name for g in gb.gears.values() for e in g.elements}
    return SignalSets(
        pressures=(),
        scored_pressures=(),
        speeds=(ENGINE_SPEED, f"w/{gb.input}", f"w/{gb.output}"),
        elements=tuple(e.name for e in net.friction if e.name in shifting or e.kind == "clutch"),
    )


@cache
def signal_sets(circuit_file: str | Path) -> SignalSets:
    """The signal sets of the gearbox a circuit file describes: its drivetrain's, and the
    pressures of its line and its cylinders."""
    circuit = load_circuit(circuit_file)
    net = load_network(circuit.mechanics)
    shifting = {net.element(e).name for g in gearbox_of(net).gears.values() for e in g.elements}
    lines = [f"p/{r.node}" for r in circuit.regulators]
    return replace(
        network_sets(circuit.mechanics),
        pressures=(*lines, *(f"p/{c.name}" for c in circuit.cylinders)),
        scored_pressures=(
            *lines,
            *(f"p/{c.name}" for c in circuit.cylinders if c.element in shifting),
        ),
    )


def reference_sets() -> SignalSets:
    return signal_sets(reference_file(DEFAULT_CIRCUIT))


def sets_of(sc: Scenario) -> SignalSets:
    """A scenario's: its circuit's on a plant model, its network's on the drivetrain alone."""
    return network_sets(sc.network) if sc.model == "drivetrain" else signal_sets(sc.network)


def recorded_sets(entry: Mapping[str, object]) -> SignalSets:
    """A scenario of a run folder (its summary entry): the signal sets of the file it ran
    on; the reference circuit's where the entry does not name one or it is gone."""
    network = entry.get("network")
    if not isinstance(network, str) or not is_file(network):
        return reference_sets()
    return network_sets(network) if entry.get("model") == "drivetrain" else signal_sets(network)
