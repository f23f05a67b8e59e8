"""Pack-contact events on a one-way clutch: F's pack contact does not lock the overrunning
freewheel."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from support import ROOT

from gbtest.plant.models import make_plant
from gbtest.scenario.load import load_scenario

PAPER_FILE = ROOT / "scenarios" / "paper_n12.toml"

COAST = (
    PAPER_FILE.read_text()
    .replace("values = [0.0, 0.0, 0.3, 0.3]", "values = [0.0, 0.0, 0.3, 0.3, 0.0]")
    .replace("times = [0.0, 1.5, 1.5, 10.0]", "times = [0.0, 1.5, 1.5, 3.9, 3.9]")
    .replace("times = [0.0, 1.0, 1.0, 3.0, 3.0], values = [0, 0, 1, 1, 0]",
             "times = [0.0, 1.0, 1.0, 3.0, 3.0, 4.0, 4.0], values = [0, 0, 1, 1, 0, 0, 1]")
    .replace("duration = 5.0", "duration = 4.6")
)  # fmt: skip


def test_pack_contact_of_f_does_not_lock_the_overrunning_freewheel(tmp_path: Path) -> None:
    """2->1 coast downshift: F is applied while FF overruns; no speed may jump.

    The shift is harsh (open loop), so accelerations change abruptly at the lock: the second
    difference of a speed stays at a few rad/s. A forced lock (the old bug) jumped the speeds
    by tens of rad/s within one event (second differences of 18-24 rad/s)."""
    (tmp_path / "coast.toml").write_text(COAST)
    sc = load_scenario(tmp_path / "coast.toml")
    for plant in (make_plant(m, sc.network, sc.inputs) for m in ("acausal", "causal")):
        tr = plant.run(sc.duration)
        late = tr["t"][1:-1] > 3.9
        for shaft in ("w/OUT", "w/x"):
            kink = np.abs(np.diff(tr[shaft], 2))[late].max()
            assert kink < 8.0, (plant.model, shaft, kink)
        assert tr["gear/actual"][-1] == 1.0  # the downshift happened
