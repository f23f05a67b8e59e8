"""Where the tests find the checkout's data: the reference parameters and the shared
validation results (imported by test modules; pytest puts tests/ on the path)."""

from __future__ import annotations

import re
import signal
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "reference"
MSL_RESULTS = ROOT.parent / "shared" / "validation" / "msl"


def lossless_reference(folder: Path) -> Path:
    """A copy of the reference circuit, powertrain and gearbox with the driveline's losses
    taken out (mesh efficiencies, open-pack and spin drag), for the tests whose closed forms
    are those of a lossless driveline; the circuit file, whose mechanics it finds beside it."""
    drag_block = re.compile(r"^\[\[drag\]\]\n(?:(?!\n\n).)*\n\n", re.M | re.S)
    loss_line = re.compile(r"^(?:efficiency|drag|drag_max) = .*\n", re.M)
    for src, dst in (
        ("hydraulics/zf5hp24.toml", "zf5hp24.toml"),
        ("powertrain/e39_540i.toml", "powertrain/e39_540i.toml"),
        ("gearbox/zf5hp24.toml", "gearbox/zf5hp24.toml"),
    ):
        text = (REFERENCE / src).read_text()
        out = folder / dst
        out.parent.mkdir(parents=True, exist_ok=True)
        text = loss_line.sub("", drag_block.sub("", text))
        # the spin losses are gone: nothing of theirs warms the oil
        out.write_text(re.sub(r', "spin_losses"(?=[^\n]*\]\n)', "", text))
    return folder / "zf5hp24.toml"


def interruptible() -> None:
    """``preexec_fn`` of a process a test stops with Ctrl-C's SIGINT: a test run started in
    the background (``cmd &`` without job control, as CI runners and nohup start it) hands
    its children SIGINT ignored, and Python then installs no handler for it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
