"""The actuator signal table: one table read by the EGS (encode) and the I/O unit (decode),
checked against its DBC and its circuit, bad entries refused in one line."""

from __future__ import annotations

from pathlib import Path

import pytest
from support import REFERENCE

from gbtest.can.actuators import check_circuit, load_actuators
from gbtest.can.dbc import Codec
from gbtest.errors import InputError
from gbtest.hydraulics.circuit import load_circuit

TABLE = REFERENCE / "egs" / "actuators.toml"
GOOD = """
[actuators]
dbc = "{dbc}"
[eds.EDS1]
frame = "EGS_ACT_1"
signal = "I_EDS1"
per_unit = 1000.0
open_load = "OpenLoadEDS1"
short = "ShortEDS1"
[mv.MV1]
frame = "EGS_ACT_1"
signal = "MV1"
open_load = "OpenLoadMV1"
short = "ShortMV1"
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "actuators.toml"
    p.write_text(text.format(dbc=REFERENCE / "gearbox.dbc"))
    load_actuators.cache_clear()
    return p


def test_the_reference_table_covers_the_reference_circuit() -> None:
    act = load_actuators(TABLE)
    circuit = load_circuit(REFERENCE / "hydraulics" / "zf5hp24.toml")
    check_circuit(act, [e.name for e in circuit.eds], [m.name for m in circuit.mvs], "c")
    assert act.names("eds") == [e.name for e in circuit.eds]
    assert act.names("mv") == circuit.routing.mvs


def test_what_the_egs_encodes_the_io_unit_decodes() -> None:
    act = load_actuators(TABLE)
    codec = Codec(act.dbc)
    currents = {name: 0.1 + 0.1 * k for k, name in enumerate(act.names("eds"))}
    states = {name: k % 2 for k, name in enumerate(act.names("mv"))}
    frames = act.encode(codec, currents, states, 2)
    got: dict[str, float] = {}
    for name, values in frames.items():
        data = codec.encode(name, values, 0)
        d = codec.decode(codec.frame(name).frame_id, data)
        assert d is not None and d.crc_ok
        got.update(act.decode(name, d.signals))
    for name, amps in currents.items():
        assert got[f"i/{name}"] == pytest.approx(amps, abs=1e-3)  # 1 mA resolution
    assert {k: got[f"mv/{k}"] for k in states} == states


def test_a_smaller_gearbox_leaves_the_other_signals_at_zero(tmp_path: Path) -> None:
    act = load_actuators(_write(tmp_path, GOOD))
    frames = act.encode(Codec(act.dbc), {"EDS1": 0.5}, {"MV1": 1}, 0)
    assert list(frames) == ["EGS_ACT_1"]
    assert frames["EGS_ACT_1"] == {"MV1": 1.0, "MV2": 0.0, "MV3": 0.0, "I_EDS1": 500.0,
                                   "I_EDS2": 0.0, "I_EDS3": 0.0}  # fmt: skip
    assert act.flags == {"OpenLoadEDS1", "ShortEDS1", "OpenLoadMV1", "ShortMV1"}


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('signal = "I_EDS1"', 'signal = "I_EDS9"',
         "eds.EDS1.signal: expected a signal of EGS_ACT_1 in"),
        ('[mv.MV1]\nframe = "EGS_ACT_1"', '[mv.MV1]\nframe = "EGS_ACTX"',
         "mv.MV1.frame: expected a frame of"),
        ('short = "ShortMV1"', 'short = "ShortMV7"', "mv.MV1.short: expected a signal of GBX_DIAG"),
        ("per_unit = 1000.0", "per_unit = -1.0", "eds.EDS1.per_unit: expected a scale > 0"),
        ('signal = "MV1"', 'signal = "I_EDS1"', "mv.MV1.signal: I_EDS1 already carries EDS1"),
        ('dbc = "', 'dbc = "nowhere/', "actuators.dbc: no DBC file"),
        ("[mv.MV1]", "[mvs.MV1]", "mvs: unknown table"),
    ],
)  # fmt: skip
def test_a_bad_entry_is_one_line_naming_file_and_field(
    tmp_path: Path, old: str, new: str, message: str
) -> None:
    path = _write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(InputError) as exc:
        load_actuators(path)
    text = str(exc.value)
    assert "\n" not in text
    assert text.startswith(str(path.name)) or str(path.name) in text.split(":")[0]
    assert message in text


def test_the_circuit_and_the_table_must_name_the_same_actuators(tmp_path: Path) -> None:
    act = load_actuators(_write(tmp_path, GOOD))
    with pytest.raises(InputError, match=r"eds: expected an entry for EDS2 of c\.toml"):
        check_circuit(act, ["EDS1", "EDS2"], ["MV1"], "c.toml")
    with pytest.raises(InputError, match=r"mv\.MV1: expected an MV of c\.toml"):
        check_circuit(act, ["EDS1"], [], "c.toml")
