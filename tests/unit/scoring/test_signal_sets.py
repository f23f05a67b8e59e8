"""The signals golden traces keep and score and report.html plots follow the gearbox: for the
5HP24 exactly the lists the goldens and reports were built with, for another gearbox its own."""

from __future__ import annotations

from support import REFERENCE, ROOT

from gbtest.scoring.signals import network_sets, reference_sets, signal_sets

# what reference/golden/*.npz hold and are scored by, and what report.html plots, in order
KEPT_5HP24 = ("p/line", "p/A", "p/B", "p/C", "p/D", "p/E", "p/F", "p/TCC", "w/engine", "w/IN",
              "w/OUT", "a/vehicle", "gear/actual")  # fmt: skip
SCORED_5HP24 = ("p/line", "p/A", "p/B", "p/C", "p/D", "p/E", "p/F", "w/engine", "w/OUT")
MODES_5HP24 = ("A", "B", "C", "D", "E", "F", "TCC")


def test_the_reference_gearbox_gives_the_lists_its_goldens_were_built_with() -> None:
    sets = reference_sets()
    assert sets.kept == KEPT_5HP24
    assert sets.scored == SCORED_5HP24
    assert sets.pressures == KEPT_5HP24[:8]
    assert sets.speeds == ("w/engine", "w/IN", "w/OUT")
    assert sets.elements == MODES_5HP24


def test_the_drivetrain_alone_plots_the_same_elements_and_no_pressure() -> None:
    sets = network_sets(REFERENCE / "powertrain" / "e39_540i.toml")
    assert sets.elements == MODES_5HP24  # not the road load nor the service brake
    assert sets.pressures == () and sets.speeds == reference_sets().speeds


def test_another_gearbox_gives_its_own() -> None:
    sets = signal_sets(ROOT / "tests" / "fixtures" / "simpson3" / "circuit.toml")
    assert sets.pressures == ("p/line", "p/C1", "p/C2", "p/B1", "p/B2")
    assert sets.scored == ("p/line", "p/C1", "p/C2", "p/B1", "p/B2", "w/engine", "w/OUT")
    assert sets.elements == ("C1", "C2", "B1", "B2")
