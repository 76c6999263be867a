"""The ScienceMode2 packets against the protocol document: the fact sheet's worked frames byte for
byte (../shared/reference/rehastim2-sciencemode2.md §3, written out here from the document, with
the checksum worked out by a polynomial division of this test's own), round trips of every
packet type, and every field's range."""
import pytest
from hypothesis import given, strategies as st

from blocks.io.rehastim2.codec import (
    BY_COMMAND, BUSY, ChannelEntry, DataLengthError, FieldError, GetStimulationMode,
    GetStimulationModeAck, Init, InitAck, InitChannelListMode, InitChannelListModeAck, PACKET_TYPES,
    PacketCounter, SinglePulse, SinglePulseAck, StartChannelListMode, StartChannelListModeAck,
    StimulationError, StopChannelListMode, StopChannelListModeAck, UnknownCommand,
    UnknownCommandError, Watchdog, channel_mask, channels_of_mask, decode, encode,
    frequency_of_main_code, inter_pulse_code_for_interval, inter_pulse_interval_ms,
    main_code_for_frequency, main_code_for_interval, main_interval_ms, parse)
from blocks.io.rehastim2.framing import RawPacket


def polynomial_crc(data: bytes) -> int:
    """CRC-8 as the remainder of data·x⁸ divided by x⁸+x²+x+1 (0x107) over GF(2), worked out on
    one big integer: independent of the codec's byte-wise loop."""
    value = int.from_bytes(data, "big") << 8
    for bit in range(value.bit_length() - 1, 7, -1):
        if value >> bit & 1:
            value ^= 0x107 << (bit - 8)
    return value


def test_the_crc_is_crc8_smbus():
    assert polynomial_crc(b"123456789") == 0xF4          # the catalogue's check value


# (packet, packet number, the frame as the document gives it, what each byte is)
WORKED = [
    (Init(version=1), 0xE0, "F0 81 89 81 56 E0 01 01 0F",
     "real device bytes (CAP): number E0, command 1, version 1; 3 bytes → length 03^55 = 56; "
     "CRC(E0 01 01) = DC → DC^55 = 89"),
    (InitAck(result=0), 0x00, "F0 81 7F 81 56 00 02 00 0F",
     "OYS: echoed number 0, command 2, result 0; CRC(00 02 00) = 2A → 7F"),
    (GetStimulationMode(), 0x01, "F0 81 76 81 57 01 0A 0F",
     "OYS: number 1, command 10 = 0A (not escaped: DOC escapes only F0 0F 81); 2 bytes → 57; "
     "CRC(01 0A) = 23 → 76"),
    (Watchdog(), 0x04, "F0 81 1D 81 57 04 04 0F",
     "OYS: number 4, command 4; CRC(04 04) = 48 → 1D"),
    (InitChannelListMode(low_frequency_factor=0, active_channels=[1], low_frequency_channels=[],
                         inter_pulse_code=0, main_code=0x0040, channel_execution=1),
     0x02, "F0 81 17 81 5C 02 1E 00 01 00 00 00 40 01 0F",
     "OYS: number 2, command 30 = 1E, n 0, active mask 01, low-frequency mask 00, t2 code 00, "
     "t1 code 00 40 (MSB first: 1 + 0.5·64 = 33 ms), execution 1; 9 bytes → 5C; CRC = 42 → 17"),
    (StartChannelListMode(entries=[ChannelEntry(mode=0, width_us=350, current_ma=5)]),
     0x03, "F0 81 E0 81 53 03 20 00 01 5E 05 0F",
     "OYS: number 3, command 32 = 20, single, 350 µs = 01 5E, 5 mA; 6 bytes → 53; CRC = B5 → E0 "
     "(OYS's table prints D0; its own byte stream and the CRC give E0)"),
    (InitChannelListMode(active_channels=[1, 2, 3, 4], inter_pulse_code=17, main_code=78),
     0x06, "F0 81 2B 81 5F 06 1E 00 81 5A 00 11 00 4E 00 0F",
     "the sheet: channels 1–4 = mask 0F, escaped as 81 5A; t2 code 17 = 11 (1.5 + 8.5 = 10 ms); "
     "t1 code 78 = 00 4E (40 ms); 10 stuffed bytes → 5F; CRC over the stuffed bytes = 7E → 2B"),
]


@pytest.mark.parametrize("packet, number, wire, why", WORKED, ids=[w[3].split(":")[0] + f" {type(w[0]).__name__}"
                                                                 for w in WORKED])
def test_worked_frames_byte_for_byte(packet, number, wire, why):
    expected = bytes.fromhex(wire)
    assert encode(packet, number) == expected
    assert decode(expected) == (number, packet)
    # the document's checksum and length bytes, worked out here from its stuffed bytes
    stuffed = expected[5:-1]
    assert expected[4] == len(stuffed) ^ 0x55
    assert expected[2] == polynomial_crc(stuffed) ^ 0x55


def test_an_escaped_packet_number_counts_in_length_and_crc_as_stuffed_bytes():
    # CAP: a device Init whose packet number F0 went out as 81 A5. Stuffed: 81 A5 01 01 (4 bytes
    # → 04^55 = 51); CRC(81 A5 01 01) = BD → BD^55 = E8
    expected = bytes.fromhex("F0 81 E8 81 51 81 A5 01 01 0F")
    assert polynomial_crc(bytes.fromhex("81 A5 01 01")) == 0xBD
    assert encode(Init(version=1), 0xF0) == expected
    assert decode(expected) == (0xF0, Init(version=1))


def test_a_wire_checksum_equal_to_the_stop_byte_stays_behind_its_81():
    # the sheet: a Watchdog with packet number 220 (DC) has wire checksum 0F; CRC(DC 04) = 5A
    expected = bytes.fromhex("F0 81 0F 81 57 DC 04 0F")
    assert polynomial_crc(bytes.fromhex("DC 04")) ^ 0x55 == 0x0F
    assert encode(Watchdog(), 220) == expected
    assert decode(expected) == (220, Watchdog())


def test_every_escape_of_the_document():
    # 0F → 81 5A, F0 → 81 A5, 81 → 81 D4; 55 and 0A are not escaped (DOC)
    update = StartChannelListMode(entries=[ChannelEntry(mode=1, width_us=0x0F, current_ma=0x55),
                                           ChannelEntry(mode=2, width_us=0x01F0 - 0x100, current_ma=0x81),
                                           ChannelEntry(mode=0, width_us=0x010A, current_ma=0x0A)])
    stuffed = bytes.fromhex("81 D4 20"                 # number 81 escaped, command 32
                            "01 00 81 5A 55"           # doublet, 15 µs = 00 0F, 85 mA = 55 as is
                            "02 00 81 A5 81 D4"        # triplet, 240 µs = 00 F0, 129 mA = 81
                            "00 01 0A 0A")             # single, 266 µs = 01 0A, 10 mA = 0A as is
    expected = bytes([0xF0, 0x81, polynomial_crc(stuffed) ^ 0x55, 0x81, len(stuffed) ^ 0x55]) + stuffed + b"\x0f"
    assert encode(update, 0x81) == expected
    assert decode(expected) == (0x81, update)


def test_the_extra_escapes_of_pysciencemode_are_read():
    # pysciencemode escapes 55 as 81 00 and 0A as 81 5F: the same packet as the DOC encoding
    stuffed = bytes.fromhex("07 20 00 01 81 5F 81 00")   # number 7, single, 266 µs, 85 mA
    wire = bytes([0xF0, 0x81, polynomial_crc(stuffed) ^ 0x55, 0x81, len(stuffed) ^ 0x55]) + stuffed + b"\x0f"
    assert decode(wire) == (7, StartChannelListMode(entries=[ChannelEntry(width_us=266, current_ma=85)]))


def test_signed_results_and_errors():
    assert encode(InitChannelListModeAck(result=BUSY), 9)[6:8] == bytes([31, 0xF8])
    assert encode(StimulationError(error=-2), 1)[6:8] == bytes([38, 0xFE])
    assert decode(encode(SinglePulseAck(result=-3), 5)).packet.result == -3
    assert decode(encode(InitAck(result=-5), 200)).packet == InitAck(result=-5)


def test_get_stimulation_mode_ack_has_its_mode_byte_only_with_result_0():
    assert encode(GetStimulationModeAck(result=0, mode=2), 1)[5:-1] == bytes([1, 11, 0, 2])
    assert encode(GetStimulationModeAck(result=-8), 1)[5:-1] == bytes([1, 11, 0xF8])
    with pytest.raises(FieldError, match="mode = None is missing"):
        GetStimulationModeAck(result=0)


def test_single_pulse_sends_channel_minus_one_and_width_msb_first():
    assert SinglePulse(channel=8, width_us=500, current_ma=130).data() == bytes([7, 0x01, 0xF4, 130])
    assert SinglePulse(channel=1, width_us=20, current_ma=0).data() == bytes([0, 0, 20, 0])


def test_main_interval_msb_first_and_code_2048_needs_bit_11():
    packet = InitChannelListMode(active_channels=[8], main_code=2048)
    assert packet.data() == bytes([0, 0x80, 0, 0, 0x08, 0x00, 0])


@pytest.mark.parametrize("hz, code", [(20, 98), (40, 48), (50, 38), (1000 / 33, 64), (1000 / 1025, 2048)])
def test_frequency_codes_of_the_document(hz, code):
    assert main_code_for_frequency(hz) == code
    assert frequency_of_main_code(code) == pytest.approx(hz)


def test_frequencies_between_the_steps_are_refused_with_the_nearest():
    with pytest.raises(FieldError) as info:
        main_code_for_frequency(30)
    assert str(info.value) == ("frequency_hz = 30 is not representable: allowed 666.667 Hz (code 1) to "
                               "0.97561 Hz (code 2048), in 0.5 ms steps of the interval (nearest: "
                               "30.303 Hz (code 64) or 29.8507 Hz (code 65))")
    for bad in (0, -5, float("nan"), float("inf"), 700, 0.5, True):
        with pytest.raises(FieldError):
            main_code_for_frequency(bad)


def test_intervals_and_codes():
    assert main_interval_ms(1) == 1.5 and main_interval_ms(2048) == 1025.0 and main_interval_ms(14) == 8.0
    assert inter_pulse_interval_ms(0) == 1.5 and inter_pulse_interval_ms(255) == 129.0
    assert inter_pulse_interval_ms(13) == 8.0
    assert main_code_for_interval(50) == 98 and inter_pulse_code_for_interval(10) == 17
    with pytest.raises(FieldError, match="0 is one-shot mode"):
        main_interval_ms(0)
    with pytest.raises(FieldError, match="main_interval_ms = 7.25 is not representable"):
        main_code_for_interval(7.25)
    with pytest.raises(FieldError, match="inter_pulse_interval_ms = 1 is not representable"):
        inter_pulse_code_for_interval(1)


def test_channel_masks():
    assert channel_mask([1, 3, 5, 7]) == 0x55 and channel_mask(range(1, 9)) == 0xFF
    assert channels_of_mask(0x81) == (1, 8)
    assert StartChannelListMode.for_channels({5: ChannelEntry(current_ma=5), 2: ChannelEntry(current_ma=2)}
                                             ).entries == (ChannelEntry(current_ma=2), ChannelEntry(current_ma=5))


@pytest.mark.parametrize("make, message", [
    (lambda: ChannelEntry(current_ma=131), "current_ma = 131 is out of range: allowed 0–130 mA"),
    (lambda: ChannelEntry(current_ma=-1), "current_ma = -1 is out of range: allowed 0–130 mA"),
    (lambda: ChannelEntry(current_ma=10.0), "current_ma = 10.0 is not an integer: allowed an integer 0–130 mA"),
    (lambda: ChannelEntry(current_ma=True), "current_ma = True is not an integer"),
    (lambda: ChannelEntry(width_us=501), "width_us = 501 is out of range: allowed 0–500 µs"),
    (lambda: ChannelEntry(mode=3), "mode = 3 is out of range: allowed 0–2 (0 single, 1 doublet, 2 triplet)"),
    (lambda: SinglePulse(channel=0, width_us=100, current_ma=1), "channel = 0 is out of range: allowed 1–8 (sent as 0–7)"),
    (lambda: SinglePulse(channel=9, width_us=100, current_ma=1), "channel = 9 is out of range"),
    (lambda: InitChannelListMode(active_channels=[9], main_code=98), "active_channels channel = 9 is out of range: allowed 1–8"),
    (lambda: InitChannelListMode(active_channels=[1, 1], main_code=98), "active_channels = (1, 1) repeats a channel"),
    (lambda: InitChannelListMode(active_channels=[1], low_frequency_channels=[0], main_code=98),
     "low_frequency_channels channel = 0 is out of range"),
    (lambda: InitChannelListMode(active_channels=[1], main_code=2049), "main_code = 2049 is out of range: allowed 0–2048 (0 = one-shot mode)"),
    (lambda: InitChannelListMode(active_channels=[1], main_code=98, inter_pulse_code=256),
     "inter_pulse_code = 256 is out of range: allowed 0–255"),
    (lambda: InitChannelListMode(active_channels=[1], main_code=98, low_frequency_factor=8),
     "low_frequency_factor = 8 is out of range: allowed 0–7"),
    (lambda: InitChannelListMode(active_channels=[1], main_code=98, channel_execution=2),
     "channel_execution = 2 is out of range: allowed 0–1"),
    (lambda: InitChannelListMode(active_channels=3, main_code=98), "active_channels = 3 is not a collection"),
    (lambda: StartChannelListMode(entries=[ChannelEntry()] * 9), "is not a list of channel entries: allowed 0–8 ChannelEntry values"),
    (lambda: GetStimulationModeAck(result=0, mode=3), "mode = 3 is out of range"),
    (lambda: InitAck(result=128), "result = 128 is out of range: allowed -128–127 (a signed byte)"),
    (lambda: encode(Watchdog(), 256), "packet number = 256 is out of range: allowed 0–255"),
    (lambda: PacketCounter(-1), "first packet number = -1 is out of range"),
])
def test_every_range_is_checked_with_the_field_and_its_range(make, message):
    with pytest.raises(FieldError) as info:
        make()
    assert message in str(info.value)


def test_wrong_data_lengths_and_unknown_commands():
    with pytest.raises(DataLengthError, match=r"command 30 \(InitChannelListMode\) has 6 data bytes: expected 7"):
        parse(RawPacket(1, 30, bytes(6)))
    with pytest.raises(DataLengthError, match="4 per active channel"):
        parse(RawPacket(1, 32, bytes(5)))
    with pytest.raises(DataLengthError, match="has 1 data bytes: expected 0"):
        parse(RawPacket(1, 4, b"\x00"))
    with pytest.raises(UnknownCommandError, match="unknown command number 99"):
        parse(RawPacket(1, 99, b""))
    with pytest.raises(FieldError, match="channel byte = 8 is out of range: allowed 0–7"):
        parse(RawPacket(1, 36, bytes([8, 0, 100, 10])))
    with pytest.raises(FieldError, match="width_us = 501"):
        parse(RawPacket(1, 32, bytes([0, 0x01, 0xF5, 10])))


def test_acks_are_the_command_number_plus_one():
    assert [cls.COMMAND for cls in PACKET_TYPES] == [1, 2, 3, 4, 10, 11, 30, 31, 32, 33, 34, 35, 36, 37, 38]
    assert BY_COMMAND[38] is StimulationError and BY_COMMAND[33] is StartChannelListModeAck


def test_packet_numbers_wrap():
    counter = PacketCounter(254)
    assert [counter.take() for _ in range(4)] == [254, 255, 0, 1]


# --- round trips of every packet type -------------------------------------------------------
results = st.integers(-128, 127)
channels = st.sets(st.integers(1, 8))
entries = st.builds(ChannelEntry, mode=st.integers(0, 2), width_us=st.integers(0, 500),
                    current_ma=st.integers(0, 130))
packets = st.one_of(
    st.builds(Init, version=st.integers(0, 255)),
    st.builds(InitAck, result=results),
    st.builds(UnknownCommand, command=st.integers(0, 255)),
    st.just(Watchdog()), st.just(GetStimulationMode()), st.just(StopChannelListMode()),
    st.builds(GetStimulationModeAck, result=st.just(0), mode=st.integers(0, 2)),
    st.builds(GetStimulationModeAck, result=results.filter(bool), mode=st.none() | st.integers(0, 2)),
    st.builds(InitChannelListMode, active_channels=channels, low_frequency_channels=channels,
              low_frequency_factor=st.integers(0, 7), inter_pulse_code=st.integers(0, 255),
              main_code=st.integers(0, 2048), channel_execution=st.integers(0, 1)),
    st.builds(InitChannelListModeAck, result=results),
    st.builds(StartChannelListMode, entries=st.lists(entries, max_size=8)),
    st.builds(StartChannelListModeAck, result=results),
    st.builds(StopChannelListModeAck, result=results),
    st.builds(SinglePulse, channel=st.integers(1, 8), width_us=st.integers(0, 500), current_ma=st.integers(0, 130)),
    st.builds(SinglePulseAck, result=results),
    st.builds(StimulationError, error=results),
)


@given(packets, st.integers(0, 255))
def test_round_trip_of_every_packet_type(packet, number):
    wire = encode(packet, number)
    assert decode(wire) == (number, packet)
    assert wire[0] == 0xF0 and wire[-1] == 0x0F and wire[1] == wire[3] == 0x81
    body = wire[5:-1]
    assert not {0xF0, 0x0F} & set(body.replace(b"\x81\xa5", b"").replace(b"\x81\x5a", b"").replace(b"\x81\xd4", b""))
    assert wire[4] ^ 0x55 == len(body) and wire[2] ^ 0x55 == polynomial_crc(body)


def test_the_largest_update_fits_the_document_limit():
    worst = StartChannelListMode(entries=[ChannelEntry(mode=2, width_us=0x1F0 - 0x100, current_ma=0x81)] * 8)
    wire = encode(worst, 0xF0)
    assert len(wire[5:-1]) == 2 + 1 + 8 * 6       # the sheet's worst case: 51 stuffed bytes
