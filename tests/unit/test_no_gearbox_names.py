"""No gearbox in the code: the 5HP24's names (its elements A-F, freewheel FF and lock-up
clutch TCC, its solenoids EDS1-5 and MV1-3 and their DBC signals, its shafts IN and OUT, its
gear list, the manual gate's M1-M5) come from the network, circuit, calibration and actuator
files, never from a string literal in ``gbtest/``. Docstrings and comments may name them (they
explain the reference gearbox); code may not, but for the allow-list below."""

from __future__ import annotations

import ast
import re

from support import ROOT

PACKAGE = ROOT / "gbtest"
NAMES = re.compile(
    r"^(?:[pfx]/|mode/|tau/|cyl/)?(?:[A-F]|FF|TCC)$"  # elements, cylinders and their signals
    r"|(?:^|[^A-Za-z])(?:I_)?EDS\d|(?:OpenLoad|Short)?MV\d"  # solenoids, their DBC signals
    r"|(?:I_|^|/)(?:EDS|MV)$"  # ... and the same put together in an f-string
    r"|EGS_ACT_\d"  # the actuator frames (the actuator signal table names them)
    r"|^(?:w/)?(?:IN|OUT)$"  # the gearbox's input and output shafts
    r"|^[2-9]$|^M\d$"  # forward gears past the first, manual-gate positions
)
# (file, literal): why it may stay
ALLOWED = {
    # the selector's positions P R N D are every automatic gearbox's (not brake D)
    **{(f, "D"): "selector position" for f in (
        "gbtest/egs/controller.py", "gbtest/egs/calibration.py", "gbtest/egs/node.py",
        "gbtest/scenario/load.py", "gbtest/scenario/checks.py", "gbtest/hydraulics/actuation.py",
        "gbtest/hydraulics/circuit.py", "gbtest/run/io_unit.py", "gbtest/bench/vehicle.py",
        "gbtest/bench/oil.py",
    )},
    ("gbtest/hydraulics/circuit.py", "A"): "the unit ampere of an EDS's currents",
    ("gbtest/plant/faults.py", "A"): "the unit ampere of the EDS current offset fault",
}  # fmt: skip


def _docstrings(tree: ast.Module) -> set[int]:
    """The ids of the docstring constants of the module, its classes and functions."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
    return out


def literals(source: str) -> list[tuple[int, str]]:
    """Every string literal of the code (f-strings' constant parts too), docstrings left out."""
    tree = ast.parse(source)
    docs = _docstrings(tree)
    return [
        (node.lineno, node.value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs
    ]


def test_no_5hp24_name_in_the_code() -> None:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        for line, text in literals(path.read_text()):
            if NAMES.search(text) and (rel, text) not in ALLOWED:
                found.append(f"{rel}:{line}: {text!r}")
    assert not found, "5HP24 names in code:\n" + "\n".join(found)


def test_the_check_sees_what_it_is_meant_to() -> None:
    """The check itself: a name in code is found, the same name in a docstring or comment not."""
    code = '"""Fills E (EDS5)."""\nx = {"E": 1}  # EDS5\ny = f"I_EDS{k}"\nz = "w/OUT"\n'
    hits = [text for _, text in literals(code) if NAMES.search(text)]
    assert sorted(hits) == ["E", "I_EDS", "w/OUT"]
    assert not [
        t for t in ("line", "lockup", "P", "N", "R", "1", "eds", "i/", "mv/") if NAMES.search(t)
    ]
