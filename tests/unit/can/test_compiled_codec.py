"""The compiled codec against cantools: every frame of the project's DBC (and of a DBC with
what the project's lacks: Motorola byte order, floats, an integer scale, signals without a
range, a multiplexer), random physical values and random payloads, bit-equal, the E2E CRC
and alive counter included (cantools' own profile-2 CRC, its DataIDList as the project
gives it)."""

from __future__ import annotations

import cantools
import pytest
from cantools.autosar.end_to_end import compute_profile2_crc
from cantools_ref import cantools_payload
from hypothesis import given, settings
from hypothesis import strategies as st

from gbtest.can.dbc import E2E_SIGNALS, Codec, Frame
from gbtest.paths import reference_dir

DBC = reference_dir() / "gearbox.dbc"

EXTRA_DBC = """VERSION ""
NS_ :
BS_:
BU_: A B

BO_ 1 MOTOROLA: 8 A
 SG_ CRC : 0|8@1+ (1,0) [0|255] "" B
 SG_ AliveCounter : 8|4@1+ (1,0) [0|15] "" B
 SG_ Flag : 12|1@1+ (1,0) [0|1] "" B
 SG_ Speed : 23|16@0+ (0.125,0) [0|8191.875] "rpm" B
 SG_ Torque : 39|12@0- (0.5,-10) [-1034|1013.5] "Nm" B
 SG_ Level : 43|10@0+ (2,4) [4|2050] "" B
 SG_ Code : 59|4@0+ (1,0) [0|15] "" B

BO_ 2 FLOATS: 8 A
 SG_ CRC : 0|8@1+ (1,0) [0|255] "" B
 SG_ AliveCounter : 8|4@1+ (1,0) [0|15] "" B
 SG_ Gain : 32|32@1- (1,0) [-1000|1000] "" B
 SG_ Unbounded : 16|16@1- (3,-7) [0|0] "" B

BO_ 3 MUXED: 8 A
 SG_ CRC : 0|8@1+ (1,0) [0|255] "" B
 SG_ AliveCounter : 8|4@1+ (1,0) [0|15] "" B
 SG_ Page M : 16|8@1+ (1,0) [0|1] "" B
 SG_ Low m0 : 24|16@1+ (0.1,0) [0|6553.5] "" B
 SG_ High m1 : 24|16@1- (1,0) [-32768|32767] "" B

BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;
BA_DEF_ BO_ "GbtestE2EDataIDList" STRING ;
BA_DEF_DEF_ "GenMsgCycleTime" 0;
BA_DEF_DEF_ "GbtestE2EDataIDList" "";
BA_ "GenMsgCycleTime" BO_ 1 10;
BA_ "GenMsgCycleTime" BO_ 2 10;
BA_ "GenMsgCycleTime" BO_ 3 10;
BA_ "GbtestE2EDataIDList" BO_ 1 "1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16";
BA_ "GbtestE2EDataIDList" BO_ 2 "17,18,19,20,21,22,23,24,25,26,27,28,29,30,31,32";
BA_ "GbtestE2EDataIDList" BO_ 3 "33,34,35,36,37,38,39,40,41,42,43,44,45,46,47,48";
VAL_ 1 Code 0 "off" 1 "on" 15 "SNA" ;
SIG_VALTYPE_ 2 Gain : 1;
"""


Pair = tuple[Codec, cantools.database.can.Database]  # the codec, and cantools' own database


@pytest.fixture(scope="module")
def pairs(tmp_path_factory: pytest.TempPathFactory) -> list[Pair]:
    """The codecs, each with a database of its own DBC that cantools alone reads (the
    reference: nothing the codec holds is touched)."""
    extra = tmp_path_factory.mktemp("dbc") / "extra.dbc"
    extra.write_text(EXTRA_DBC)
    return [(Codec(p), cantools.database.load_file(str(p), strict=True)) for p in (DBC, extra)]


def frames(pairs: list[Pair]) -> list[tuple[Codec, Frame, cantools.database.can.Message]]:
    return [(c, f, db.get_message_by_frame_id(f.frame_id)) for c, db in pairs
            for f in c.by_name.values()]  # fmt: skip


def reference(fr: Frame, msg: cantools.database.can.Message, values: dict[str, float],
              counter: int) -> bytes:  # fmt: skip
    """What cantools makes of the frame (``cantools_ref``), the frame's DataIDList as the
    codec read it."""
    return cantools_payload(msg, fr.data_ids, fr.limits, values, counter)


def physical(fr: Frame, name: str) -> st.SearchStrategy[float]:
    """Values of a signal: anywhere in and around its range, and on its raw grid."""
    sig = fr.message.get_signal_by_name(name)
    lo, hi = fr.limits.get(name, (-1e4, 1e4))
    span = hi - lo
    grid = st.integers(0, 1 << sig.length).map(lambda r: lo + r * sig.scale)
    around = st.floats(lo - 0.1 * span - 1.0, hi + 0.1 * span + 1.0)
    inside = st.floats(lo, hi)
    if sig.is_float:
        return inside
    return st.one_of(inside, grid, around, st.sampled_from([lo, hi]))


def _mux_values(fr: Frame, data: st.DataObject) -> dict[str, float]:
    page = data.draw(st.sampled_from([0, 1]))
    name = "Low" if page == 0 else "High"
    return {"Page": float(page), name: data.draw(physical(fr, name))}


@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_encode_is_bit_equal_to_cantools_with_e2e(pairs: list[Pair], data: st.DataObject) -> None:
    for codec, fr, msg in frames(pairs):
        counter = data.draw(st.integers(0, 15))
        if fr.message.is_multiplexed():
            values = _mux_values(fr, data)
        else:
            values = {n: data.draw(physical(fr, n)) for n in fr.signals}
        try:
            want = reference(fr, msg, values, counter)
        except OverflowError:  # a signal without a range, its value beyond its bits
            with pytest.raises(OverflowError):
                codec.encode(fr.name, values, counter)
            continue
        assert codec.encode(fr.name, values, counter) == want, (fr.name, values, counter)
        if not fr.message.is_multiplexed():
            ordered = fr.layout.pack(tuple(values[n] for n in fr.signals), counter)
            assert ordered == want
            back = list(reversed(fr.signals))
            packer = fr.layout.packer(back)
            assert packer(tuple(values[n] for n in back), counter) == want


@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_decode_equals_cantools_on_any_payload(pairs: list[Pair], data: st.DataObject) -> None:
    for codec, fr, msg in frames(pairs):
        payload = data.draw(st.binary(min_size=fr.length, max_size=fr.length))
        if fr.message.is_multiplexed():  # a page the frame has (cantools refuses others)
            payload = payload[:2] + bytes([data.draw(st.sampled_from([0, 1]))]) + payload[3:]
        d = codec.decode(fr.frame_id, payload)
        assert d is not None
        values = msg.decode(payload, decode_choices=False, scaling=True)
        assert isinstance(values, dict)
        want = {k: float(v) for k, v in values.items() if k not in E2E_SIGNALS}
        # same numbers, bit for bit (NaN, from a float signal's bits, equal to itself here)
        assert _bits(d.signals) == _bits(want), fr.name
        assert list(d.signals) == list(want)  # in the frame's order
        assert d.counter == values["AliveCounter"]
        assert d.crc_ok == (compute_profile2_crc(payload, fr.data_id(payload)) == payload[0])
        if not fr.message.is_multiplexed():
            assert _bits(dict(zip(fr.signals, fr.layout.unpack(payload), strict=True))) == _bits(
                want
            )
            some = fr.signals[::2]
            assert _bits(dict(zip(some, fr.layout.unpacker(some)(payload), strict=True))) == (
                _bits({k: want[k] for k in some})
            )


def _bits(values: dict[str, float]) -> dict[str, str]:
    return {k: float(v).hex() for k, v in values.items()}


def test_the_extra_dbc_has_what_the_project_lacks(pairs: list[Pair]) -> None:
    project, extra = pairs[0][0], pairs[1][0]
    mot = extra.frame("MOTOROLA").layout
    assert all(b.big_endian for n, b in mot.fields.items() if n != "Flag")
    assert mot.fields["Level"].to_raw == "call"  # cantools' integer-scale divmod
    assert extra.frame("FLOATS").layout.fields["Gain"].is_float
    assert "Unbounded" not in extra.frame("FLOATS").limits
    assert not extra.frame("MUXED").layout.compiled  # cantools' encode and decode
    assert all(f.layout.compiled for f in project.by_name.values())


def test_a_value_that_does_not_fit_its_bits_is_refused_as_cantools_refuses_it(
    pairs: list[Pair],
) -> None:
    project, extra = pairs[0][0], pairs[1][0]
    fr = extra.frame("FLOATS")
    assert fr.layout.fields["Unbounded"].checked
    with pytest.raises(OverflowError, match=r"FLOATS\.Unbounded: raw value 100005 does not fit"):
        extra.encode("FLOATS", {"Gain": 1.0, "Unbounded": 300_007.0}, 0)
    with pytest.raises(OverflowError):
        fr.message.encode({"CRC": 0, "AliveCounter": 0, "Gain": 1.0, "Unbounded": 300_007.0})
    # clamped to a range that fits, a value never needs the check
    assert not any(b.checked for f in project.by_name.values() for b in f.layout.fields.values())


def test_a_packer_needs_every_signal_once(pairs: list[Pair]) -> None:
    lay = pairs[0][0].frame("ENG_1").layout
    with pytest.raises(ValueError, match="a packer needs each of"):
        lay.packer(lay.names[:-1])
    with pytest.raises(ValueError, match="no signal Nope"):
        lay.unpacker(["Nope"])
