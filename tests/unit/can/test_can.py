"""The DBC contract, E2E protection and bus profiles."""

from __future__ import annotations

import errno
import socket
import struct
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import can
import pytest
from support import REFERENCE

from gbtest.can.bus import GARBLED_PASSED, BusUnavailable, Port, open_bus, parse_bus
from gbtest.can.dbc import Codec, E2EReceiver
from gbtest.can.record import RecordingPort
from gbtest.errors import InputError

DBC = REFERENCE / "gearbox.dbc"


def crc8_autosar(data: bytes) -> int:
    """CRC-8/AUTOSAR written out (poly 0x2F, init 0xFF, xorout 0xFF): independent of cantools."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x2F) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def socketcan_available(channel: str = "vcan0") -> tuple[bool, str]:
    if not hasattr(socket, "AF_CAN"):
        return False, "no AF_CAN in this Python"
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError as e:
        return False, f"kernel without CAN support ({errno.errorcode.get(e.errno, e.errno)})"
    try:
        s.bind((channel,))
        return True, "ok"
    except OSError as e:
        return False, f"{channel}: {errno.errorcode.get(e.errno, e.errno)}"
    finally:
        s.close()


def test_table_crc_equals_cantools_profile2() -> None:
    from cantools.autosar.end_to_end import compute_profile2_crc

    from gbtest.can.dbc import profile2_crc

    rng = __import__("random").Random(4)
    for _ in range(200):
        payload = bytes(rng.randrange(256) for _ in range(rng.choice((2, 4, 8))))
        data_id = rng.randrange(256)
        assert profile2_crc(payload, data_id) == compute_profile2_crc(payload, data_id)


def test_dbc_frames_cycle_times_and_e2e_ids() -> None:
    codec = Codec(DBC)
    egs = {f.name for f in codec.sent_by("EGS")}
    assert egs == {"EGS_ACT_1", "EGS_ACT_2", "EGS_STATUS", "EGS_TORQUE_REQ"}
    read = {f.name for f in codec.by_name.values()} - egs
    assert read == {"ENG_1", "CHASSIS_1", "GBX_SENSORS", "GBX_DIAG", "HEALTH_ECM", "HEALTH_DSC"}
    assert codec.frame("ENG_1").cycle_s == 0.010 and codec.frame("HEALTH_ECM").cycle_s == 0.100
    ids = [i for f in codec.by_name.values() for i in f.data_ids]  # 16 per frame, all distinct
    assert all(len(f.data_ids) == 16 for f in codec.by_name.values())
    assert len(set(ids)) == len(ids) and all(ids)


def test_every_counter_takes_its_data_id_from_the_list_as_cantools_computes_it() -> None:
    """cantools' own profile-2 CRC of a message with AUTOSAR E2E properties (its DataIDList
    indexed by the counter, as the specification has it) equals the codec's, for every
    counter value; the data ID of another counter fails the check."""
    from cantools.autosar.end_to_end import compute_profile2_crc
    from cantools.database.can.formats.arxml import (
        AutosarEnd2EndProperties,
        AutosarMessageSpecifics,
    )

    codec = Codec(DBC)
    fr = codec.frame("ENG_1")
    msg = fr.message
    e2e = AutosarEnd2EndProperties()
    e2e.category, e2e.data_ids, e2e.payload_length = "Profile2", list(fr.data_ids), fr.length
    msg.autosar = AutosarMessageSpecifics()
    msg.autosar._e2e = e2e  # cantools reads it from ARXML only; set as its parser does
    values = {"EngineSpeed": 1800.0, "EngineTorqueActual": 90.0, "DriverDemandTorque": 95.0,
              "PedalPosition": 20.0, "TorqueInterventionAck": 0.0}  # fmt: skip
    for counter in range(16):
        raw = codec.encode("ENG_1", values, counter)
        assert raw[0] == compute_profile2_crc(raw, msg)
        assert raw[0] == crc8_autosar(raw[1:] + bytes([fr.data_ids[counter]]))
        other = fr.data_ids[(counter + 1) % 16]
        assert raw[0] != crc8_autosar(raw[1:] + bytes([other]))  # one data ID would not do


def test_a_dbc_without_a_full_data_id_list_is_refused(tmp_path: Path) -> None:
    text = DBC.read_text()
    bad = tmp_path / "bad.dbc"
    bad.write_text(text.replace('BO_ 256 "16,17,18,19,20,21,22,23,24,25,26,27,28,29,30,31"',
                                'BO_ 256 "16,17,18"'))  # fmt: skip
    with pytest.raises(InputError, match=r"ENG_1\.GbtestE2EDataIDList: expected the E2E "
                       r"profile 2 DataIDList: 16 comma-separated data IDs 0-255"):  # fmt: skip
        Codec(bad)


def test_round_trip_scaling_counter_and_crc() -> None:
    codec = Codec(DBC)
    values = {"EngineSpeed": 2512.25, "EngineTorqueActual": -37.5, "DriverDemandTorque": 120.0,
              "PedalPosition": 31.2, "TorqueInterventionAck": 1.0}  # fmt: skip
    raw = codec.encode("ENG_1", values, counter=7, strict=True)
    assert raw[1] & 0x0F == 7
    assert raw[0] == crc8_autosar(raw[1:] + bytes([codec.frame("ENG_1").data_ids[7]]))
    d = codec.decode(0x100, raw)
    assert d is not None and d.crc_ok and d.counter == 7
    assert d.signals["EngineSpeed"] == 2512.25 and d.signals["EngineTorqueActual"] == -37.5
    assert d.signals["PedalPosition"] == pytest.approx(31.2)
    bad = bytes([raw[0], raw[1], raw[2] ^ 0x01, *raw[3:]])
    assert not codec.decode(0x100, bad).crc_ok  # type: ignore[union-attr]
    assert codec.decode(0x7FF, raw) is None
    short = codec.decode(0x100, raw[:7])
    assert short is not None and not short.crc_ok


def test_range_clamped_in_the_loop_refused_at_the_boundary() -> None:
    codec = Codec(DBC)
    mv = {"MV1": 0.0, "MV2": 1.0, "MV3": 0.0}
    raw = codec.encode("EGS_ACT_1", {"I_EDS1": 5000.0, "I_EDS2": -3.0, "I_EDS3": 700.0, **mv}, 0)
    d = codec.decode(0x200, raw)
    assert d is not None and d.signals["I_EDS1"] == 4095 and d.signals["I_EDS2"] == 0
    with pytest.raises(InputError, match=r"EGS_ACT_1\.I_EDS1: 5000 is outside \[0, 4095\]"):
        codec.encode(
            "EGS_ACT_1", {"I_EDS1": 5e3, "I_EDS2": 0.0, "I_EDS3": 0.0, **mv}, 0, strict=True
        )


def test_e2e_receiver_counts_lost_frozen_and_corrupt_frames() -> None:
    codec = Codec(DBC)
    rx = E2EReceiver()
    frames = [codec.encode("HEALTH_ECM", {}, c) for c in (0, 1, 2, 4, 4, 5)]
    oks = [rx.check(codec.decode(0x130, f)) for f in frames]  # type: ignore[arg-type]
    assert oks == [True, True, True, False, False, True]
    assert rx.counter_errors == 2 and rx.crc_errors == 0
    corrupt = bytearray(codec.encode("HEALTH_ECM", {}, 6))
    corrupt[0] ^= 0xFF
    assert not rx.check(codec.decode(0x130, bytes(corrupt)))  # type: ignore[arg-type]
    assert rx.crc_errors == 1 and rx.consecutive_errors == 1


def test_bad_dbc_is_refused_with_one_line(tmp_path) -> None:  # type: ignore[no-untyped-def]
    text = DBC.read_text()
    bad = tmp_path / "bad.dbc"
    bad.write_text(
        text.replace(
            ' SG_ AliveCounter : 8|4@1+ (1,0) [0|15] "" EGS\n SG_ BrakePressed',
            " SG_ BrakePressed",
            1,
        )
    )
    with pytest.raises(
        InputError, match="CHASSIS_1: every frame needs the signals CRC and AliveCounter"
    ):
        Codec(bad)
    broken = tmp_path / "broken.dbc"
    broken.write_text("BO_ nonsense")
    with pytest.raises(InputError, match="not a valid DBC"):
        Codec(broken)


def test_bus_profiles_parse_and_virtual_round_trip() -> None:
    spec = parse_bus("virtual:unit-test", bitrate=500000)
    assert spec.lock_step and str(spec) == "virtual:unit-test"
    with pytest.raises(InputError, match="--bus: expected INTERFACE:CHANNEL"):
        parse_bus("vcan0")
    a, b = open_bus(spec), open_bus(spec)
    try:
        a.send(can.Message(arbitration_id=0x100, data=bytes(8), is_extended_id=False))
        msg = b.recv(1.0)
        assert msg is not None and msg.arbitration_id == 0x100
    finally:
        a.shutdown()
        b.shutdown()


@pytest.mark.parametrize(
    "text", ["socketcan:vcan_missing", "serial:/dev/does-not-exist", "nosuchiface:x"]
)
def test_unavailable_bus_is_one_line_infrastructure_error(text: str) -> None:
    if text.startswith("socketcan") and socketcan_available("vcan_missing")[0]:
        pytest.skip("a vcan_missing interface exists here")
    with pytest.raises(BusUnavailable) as exc:
        open_bus(parse_bus(text))
    assert exc.value.exit_code == 3 and "\n" not in str(exc.value) and text in str(exc.value)


def test_bus_from_a_config_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from gbtest.can.bus import bus_from_config

    cfg = tmp_path / "gbtest.toml"
    cfg.write_text('[bus]\ninterface = "pcan"\nchannel = "PCAN_USBBUS1"\nbitrate = 500000\n')
    spec = bus_from_config(str(cfg))
    assert (spec.interface, spec.channel, spec.bitrate) == ("pcan", "PCAN_USBBUS1", 500000)
    cfg.write_text('[bus]\ninterface = "socketcan"\nchanel = "can0"\n')
    with pytest.raises(InputError, match=r"gbtest\.toml: bus\.chanel: unknown field; did you "
                       r"mean channel\?"):  # fmt: skip
        bus_from_config(str(cfg))
    cfg.write_text('[bus]\ninterface = "vector"\nchannel = "0"\napp_name = [1]\n')
    with pytest.raises(InputError, match=r"bus\.app_name: expected a string, number or"):
        bus_from_config(str(cfg))
    cfg.write_text('[bus]\ninterface = "socketcan"\n')
    with pytest.raises(InputError, match=r"bus\.channel: expected the channel"):
        bus_from_config(str(cfg))


def test_a_bus_table_passes_the_interface_s_own_options_to_python_can(tmp_path: Path) -> None:
    """Vector's app_name, CAN FD's fd and data_bitrate: gbtest does not know them, python-can
    does; the virtual interface's receive_own_messages shows that they arrive."""
    from gbtest.can.bus import bus_from_config

    cfg = tmp_path / "gbtest.toml"
    cfg.write_text('[bus]\ninterface = "virtual"\nchannel = "opts"\nreceive_own_messages = true\n'
                   'rx_queue_size = 64\n')  # fmt: skip
    spec = bus_from_config(str(cfg))
    assert spec.options == (("receive_own_messages", True), ("rx_queue_size", 64))
    bus = open_bus(spec)
    try:
        bus.send(can.Message(arbitration_id=0x123, data=bytes(2), is_extended_id=False))
        echo = bus.recv(1.0)  # only with receive_own_messages does a bus hear itself
        assert echo is not None and echo.arbitration_id == 0x123
    finally:
        bus.shutdown()


def test_config_section_picks_a_section_of_python_can_s_configuration(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / ".canrc").write_text(
        "[default]\ninterface = virtual\nchannel = plain\n\n"
        "[bench]\ninterface = virtual\nchannel = bench-bus\n"
    )
    monkeypatch.setenv("HOME", str(tmp_path))
    for var in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG"):
        monkeypatch.delenv(var, raising=False)
    spec = parse_bus("config:bench")
    assert (spec.interface, spec.channel, str(spec)) == ("config", "bench", "config:bench")
    for text, channel in (("config:bench", "bench-bus"), ("config", "plain")):
        bus, peer = open_bus(parse_bus(text)), can.Bus(interface="virtual", channel=channel)
        try:
            peer.send(can.Message(arbitration_id=0x42, data=b"\x01", is_extended_id=False))
            got = bus.recv(1.0)
            assert got is not None and got.arbitration_id == 0x42, text
        finally:
            bus.shutdown()
            peer.shutdown()


@pytest.mark.vcan
@pytest.mark.skipif(not socketcan_available()[0], reason=f"vcan0: {socketcan_available()[1]}")
def test_vcan_round_trip() -> None:
    a, b = open_bus(parse_bus("socketcan:vcan0")), open_bus(parse_bus("socketcan:vcan0"))
    try:
        a.send(can.Message(arbitration_id=0x210, data=bytes(8), is_extended_id=False))
        msg = b.recv(1.0)
        assert msg is not None and msg.arbitration_id == 0x210
    finally:
        a.shutdown()
        b.shutdown()


class _Refusing(can.BusABC):  # type: ignore[misc]
    """A bus whose send fails as told."""

    def __init__(self, error: Exception) -> None:
        super().__init__(channel="refusing")
        self.error = error

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        raise self.error

    def _recv_internal(self, timeout: float | None) -> tuple[None, bool]:
        return None, False


def test_a_frame_the_bus_does_not_drain_is_counted_and_not_logged() -> None:
    """A full queue or a write timeout: the frame is dropped and counted (the loop's watchdog
    decides), and the CAN log does not show it as sent."""
    full = can.CanOperationError("Transmit buffer full")  # socketcan's words
    for error in (can.CanTimeoutError("write timeout"), full):
        port = Port(_Refusing(error), threaded=False)
        recorder = RecordingPort(port)
        assert recorder.send(can.Message(arbitration_id=0x10, data=b"\0")) is False
        assert port.unsent == 1 and port.unsent_since is not None
        assert recorder.messages == []


def test_a_port_that_is_gone_is_an_infrastructure_error_at_once() -> None:
    port = Port(_Refusing(can.CanOperationError("writing to closed port")), threaded=False)
    with pytest.raises(BusUnavailable, match="cannot send: writing to closed port"):
        port.send(can.Message(arbitration_id=0x10, data=b"\0"))
    assert port.unsent == 0


class _Line:
    """What Port touches of pyserial's port."""

    write_timeout: float | None = None

    def reset_input_buffer(self) -> None:
        return None


class _Torn(can.BusABC):
    """A serial link's reads (``serial``: with a pyserial port, as python-can's serial
    interface has), scripted: each item a frame or what python-can raises."""

    def __init__(self, script: list[can.Message | Exception], serial: bool = True) -> None:
        super().__init__(channel="torn")
        self.script = script
        self.channel_info = "torn"
        if serial:
            self._ser = _Line()

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        return None

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if not self.script:
            time.sleep(min(timeout or 0.0, 0.01))
            return None, False
        item = self.script.pop(0)
        if isinstance(item, Exception):
            raise item
        return item, False


@contextmanager
def _reader(script: list[can.Message | Exception], serial: bool = True) -> Iterator[Port]:
    """A port whose reader thread plays the script, shut down after."""
    port = Port(_Torn(script, serial), True)
    try:
        yield port
    finally:
        port.shutdown()


def _read_all(port: Port) -> list[can.Message]:
    """What the port's reader has read once its script is played (its failure raised)."""
    script = port.bus.script  # type: ignore[attr-defined]
    deadline = time.monotonic() + 2.0
    while script and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.1)  # the last read handed over, or the reader's failure set
    return port.drain()


TORN = can.CanOperationError("invalid delimiter byte while reading message: 10")


def test_a_torn_frame_is_passed_over_and_counted() -> None:
    """A node killed in the middle of a write leaves a torn frame on a serial line: the reader
    passes over it (and the one or two the resynchronisation costs) and reads on."""
    frame = can.Message(arbitration_id=0x10, data=b"\1")
    with _reader([TORN, struct.error("unpack requires a buffer of 4 bytes"), frame]) as port:
        assert [m.arbitration_id for m in _read_all(port)] == [0x10]
        assert port.garbled == 2 and port.failure is None


def test_garbage_frame_after_frame_is_an_infrastructure_error() -> None:
    with _reader([TORN] * (GARBLED_PASSED + 1)) as port:
        with pytest.raises(BusUnavailable, match="receive thread stopped: CanOperationError: "
                                                 "invalid delimiter"):  # fmt: skip
            _read_all(port)
        assert port.garbled == GARBLED_PASSED


def test_only_a_serial_line_tears_frames() -> None:
    """Elsewhere what looks like a torn frame is a port that is gone (a closed socket's
    select raises ValueError): the reader stops at once."""
    gone = ValueError("file descriptor cannot be a negative integer")
    with _reader([gone], serial=False) as port:
        with pytest.raises(BusUnavailable, match="negative integer"):
            _read_all(port)
        assert port.garbled == 0


def test_a_port_that_is_gone_stops_the_reader_at_once() -> None:
    with _reader([can.CanOperationError("could not read from serial")]) as port:
        with pytest.raises(BusUnavailable, match="could not read from serial"):
            _read_all(port)
        assert port.garbled == 0
