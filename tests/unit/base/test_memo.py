"""gbtest.memo: what a process keeps between runs is kept by content (an edited file misses,
under the same path), handed out as copies where a run changes it, and bounded."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from support import REFERENCE

from gbtest import memo
from gbtest.can.dbc import load_codec
from gbtest.hydraulics.circuit import load_circuit
from gbtest.mechanics.loader import load_network
from gbtest.parameters import vehicle as vehicle_parameters
from gbtest.plant.causal_pack import pack


@pytest.fixture(autouse=True)
def fresh() -> Iterator[None]:
    memo.clear()
    yield
    memo.clear()


@pytest.fixture
def gearbox(tmp_path: Path) -> Path:
    """A copy of the reference powertrain, its gearbox and circuit, to edit; the circuit."""
    for rel in ("powertrain/e39_540i.toml", "gearbox/zf5hp24.toml", "hydraulics/zf5hp24.toml"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(REFERENCE / rel, tmp_path / rel)
    circuit = tmp_path / "hydraulics" / "zf5hp24.toml"
    # its drivetrain the copy beside it (the reference's by default)
    _edit(circuit, '"powertrain/e39_540i.toml"', '"../powertrain/e39_540i.toml"')
    return circuit


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))


def _body(net_path: Path) -> float:
    """The inertia of the vehicle's body shaft (its mass on the wheel radius)."""
    net = load_network(net_path)
    return net.shafts[net.index["body"]].J


def test_an_edited_network_file_misses(gearbox: Path) -> None:
    net_path = gearbox.parent.parent / "powertrain" / "e39_540i.toml"
    before = _body(net_path)
    networks = memo.kinds()["network"]
    misses = networks.stats.misses  # the powertrain, and its gearbox on its own
    assert _body(net_path) == before
    assert (networks.stats.hits, networks.stats.misses) == (1, misses)
    _edit(net_path, "mass = 1780.0", "mass = 2300.0")
    after = _body(net_path)
    assert after > before  # the file's new content, not the entry of its path
    assert networks.stats.misses == misses + 1


def test_an_edited_include_misses(gearbox: Path) -> None:
    """The gearbox is an include of the powertrain: its content is part of the entry's."""
    net_path = gearbox.parent.parent / "powertrain" / "e39_540i.toml"
    gb = gearbox.parent.parent / "gearbox" / "zf5hp24.toml"
    j_in = load_network(net_path).shafts
    _edit(gb, "J = 0.030         # kg·m², input shaft", "J = 0.045         # kg·m², input shaft")
    assert [s.J for s in load_network(net_path).shafts] != [s.J for s in j_in]


def test_an_edited_circuit_misses_and_its_mode_systems_follow_the_network(gearbox: Path) -> None:
    c = load_circuit(gearbox)
    assert c.pumps[0].displacement == 16e-6
    _edit(gearbox, "displacement = 16e-6", "displacement = 18e-6")
    assert load_circuit(gearbox).pumps[0].displacement == 18e-6
    # the mode operators: kept for equal inertias and rows, derived again for others
    a = pack(c, load_network(c.mechanics), 1e-3).arrays["A_all"]
    assert pack(c, load_network(c.mechanics), 1e-3).arrays["A_all"] is a
    _edit(c.mechanics, "mass = 1780.0", "mass = 2300.0")
    b = pack(c, load_network(c.mechanics), 1e-3).arrays["A_all"]
    assert b is not a and not np.array_equal(b, a, equal_nan=True)


def test_each_load_is_a_copy_a_run_may_change(gearbox: Path) -> None:
    net_path = gearbox.parent.parent / "powertrain" / "e39_540i.toml"
    first = load_network(net_path)
    first.friction[0].mu_factor = 0.1  # a fault, as a run sets it
    first.shafts[0].J = 99.0
    second = load_network(net_path)
    assert second is not first
    assert second.friction[0].mu_factor == 1.0 and second.shafts[0].J != 99.0
    c = load_circuit(gearbox)
    c.pumps[0].delivery = 0.2
    assert load_circuit(gearbox).pumps[0].delivery == 1.0


def test_each_kind_is_bounded(gearbox: Path) -> None:
    net_path = gearbox.parent.parent / "powertrain" / "e39_540i.toml"
    for i in range(memo.ENTRIES + 3):  # as many gearboxes: each mass another network
        load_network(net_path, parameters=vehicle_parameters({"mass": 1500.0 + i}))
    assert len(memo.kinds()["network"]) == memo.ENTRIES
    # the newest is kept, the oldest dropped
    stats = memo.kinds()["network"].stats
    misses = stats.misses
    load_network(net_path, parameters=vehicle_parameters({"mass": 1500.0 + memo.ENTRIES + 2}))
    assert stats.misses == misses
    load_network(net_path, parameters=vehicle_parameters({"mass": 1500.0}))
    assert stats.misses == misses + 1


def test_a_memo_drops_the_least_recently_used() -> None:
    m: memo.Memo[int] = memo.Memo("test", size=2)
    built: list[str] = []

    def build(key: str) -> int:
        built.append(key)
        return len(built)

    for key in ("a", "b", "a", "c", "a", "b"):
        m.get(key, lambda key=key: build(key))  # type: ignore[misc]
    assert built == ["a", "b", "c", "b"]  # "a" used again before "c" came: "b" went
    assert len(m) == 2


def test_off_loads_afresh(gearbox: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(memo.OFF, "off")
    load_circuit(gearbox)
    load_circuit(gearbox)
    assert len(memo.kinds()["circuit"]) == 0


def test_a_dbc_is_compiled_once_per_content(tmp_path: Path) -> None:
    dbc = tmp_path / "gearbox.dbc"
    shutil.copy(REFERENCE / "gearbox.dbc", dbc)
    first = load_codec(dbc)
    assert load_codec(dbc) is first  # shared: nothing writes into a codec
    _edit(dbc, 'BA_ "GenMsgCycleTime" BO_ 529 10;', 'BA_ "GenMsgCycleTime" BO_ 529 20;')
    edited = load_codec(dbc)
    assert edited is not first and edited.frame("EGS_TORQUE_REQ").cycle_s == 0.02
    assert first.frame("EGS_TORQUE_REQ").cycle_s == 0.01
