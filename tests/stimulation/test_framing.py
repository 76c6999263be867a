"""ScienceMode2 framing: stuffing, the streaming decoder's resynchronisation (garbage, a lost byte,
a bare start byte inside a frame) and bad-frame reports, and hypothesis fuzz of the decoder."""
from hypothesis import given, settings, strategies as st

from blocks.io.rehastim2.framing import (BadFrame, FrameDecoder, Garbage, RawPacket, crc8, frame,
                                         stuff, unstuff)


def feed_all(chunks) -> list:
    decoder = FrameDecoder()
    out = []
    for chunk in chunks:
        out += decoder.feed(chunk)
    return out


def packets(items) -> list[tuple[int, int, bytes]]:
    return [(i.number, i.command, i.data) for i in items if isinstance(i, RawPacket)]


def covered(items) -> bytes:
    """The bytes the decoder's items account for, in order."""
    return b"".join(i.data if isinstance(i, Garbage) else i.frame for i in items)


def test_crc_check_value():
    assert crc8(b"123456789") == 0xF4 and crc8(b"") == 0


def test_stuffing_escapes_only_f0_0f_81_and_unstuffing_reads_any_escape():
    assert stuff(bytes([0xF0, 0x0F, 0x81, 0x55, 0x0A, 0x00])) == bytes.fromhex("81 A5 81 5A 81 D4 55 0A 00")
    assert unstuff(bytes.fromhex("81 A5 81 5A 81 D4 81 00 81 5F 33")) == bytes([0xF0, 0x0F, 0x81, 0x55, 0x0A, 0x33])


WATCHDOG_4 = bytes.fromhex("F0 81 1D 81 57 04 04 0F")     # the sheet's worked frame
INIT_E0 = bytes.fromhex("F0 81 89 81 56 E0 01 01 0F")


def test_frames_split_anywhere_are_found():
    stream = WATCHDOG_4 + INIT_E0
    for cut in range(len(stream) + 1):
        assert packets(feed_all([stream[:cut], stream[cut:]])) == [(4, 4, b""), (0xE0, 1, b"\x01")]
    assert packets(feed_all([bytes([b]) for b in stream])) == [(4, 4, b""), (0xE0, 1, b"\x01")]


def test_garbage_between_frames_is_reported_and_skipped():
    items = feed_all([b"\x00\x55\x0f" + WATCHDOG_4 + b"\xaa"])
    assert items[0] == Garbage(b"\x00\x55\x0f") and items[-1] == Garbage(b"\xaa")
    assert packets(items) == [(4, 4, b"")]


def test_a_bare_start_byte_inside_a_frame_drops_the_partial_frame():
    items = feed_all([WATCHDOG_4[:6] + INIT_E0])
    assert isinstance(items[0], BadFrame) and items[0].reason == "start byte inside a frame"
    assert items[0].frame == WATCHDOG_4[:6] and items[0].number == 4
    assert packets(items) == [(0xE0, 1, b"\x01")]


def test_a_bad_checksum_is_reported_with_the_packet_number_and_command():
    broken = bytearray(frame(bytes([0x81, 30]) + bytes(7)))   # number 81 goes out escaped
    broken[2] ^= 0x01
    (item,) = feed_all([bytes(broken)])
    assert isinstance(item, BadFrame) and item.reason.startswith("bad checksum")
    assert (item.number, item.command) == (0x81, 30)


def test_a_lost_byte_is_a_bad_length_reported_with_the_packet_number():
    whole = frame(bytes([17, 32, 0, 1, 0x5E, 5]))
    (item,) = feed_all([whole[:8] + whole[9:]])
    assert item.reason == "bad length: the frame says 6 bytes, 5 came"
    assert (item.number, item.command) == (17, 32)


def test_short_and_headless_frames():
    (short,) = feed_all([bytes.fromhex("F0 81 55 81 54 07 0F")])    # length 1, CRC of 07 is wrong
    assert isinstance(short, BadFrame)
    (one,) = feed_all([bytes([0xF0, 0x81, crc8(b"\x07") ^ 0x55, 0x81, 0x54, 0x07, 0x0F])])
    assert one.reason == "too short: no packet number and command" and one.number == 7
    (headless,) = feed_all([bytes.fromhex("F0 01 02 03 04 0F")])
    assert headless.reason.startswith("bad header") and headless.number is None


def test_a_frame_that_never_stops_is_dropped():
    items = feed_all([b"\xf0" + b"\x01" * 300 + WATCHDOG_4])
    assert items[0].reason == "no stop byte within 259 bytes"
    assert isinstance(items[1], Garbage) and packets(items) == [(4, 4, b"")]


def test_a_frame_whose_start_byte_follows_garbage_ending_in_81_is_found():
    # garbage F0 81 makes the frame's own F0 look escaped; the decoder looks again from there
    items = feed_all([b"\xf0\x81" + WATCHDOG_4])
    assert packets(items) == [(4, 4, b"")] and covered(items) == b"\xf0\x81" + WATCHDOG_4


def test_a_checksum_byte_equal_to_the_start_byte_is_not_a_start():
    payload = next(bytes([n, 4]) for n in range(256) if crc8(stuff(bytes([n, 4]))) ^ 0x55 == 0xF0)
    wire = frame(payload)
    assert wire[2] == 0xF0
    assert packets(feed_all([wire])) == [(payload[0], 4, b"")]


# --- fuzz -------------------------------------------------------------------------------------
payloads = st.builds(lambda number, command, data: bytes([number, command]) + data,
                     st.integers(0, 255), st.integers(0, 255), st.binary(max_size=60))
# garbage rich in the bytes that matter to a frame scanner
garbage = st.lists(st.one_of(st.sampled_from([0xF0, 0x0F, 0x81, 0x55]), st.integers(0, 255)),
                   max_size=40).map(bytes)


def split(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts})
    return [data[a:b] for a, b in zip([0] + points, points + [len(data)])]


@settings(max_examples=300)
@given(st.binary(max_size=400), st.lists(st.integers(0, 400), max_size=6))
def test_random_bytes_never_crash_the_decoder_and_every_byte_is_accounted_for(data, cuts):
    decoder = FrameDecoder()
    items = []
    for chunk in split(data, cuts):
        items += decoder.feed(chunk)
    assert all(isinstance(i, (RawPacket, BadFrame, Garbage)) for i in items)
    seen = covered(items)
    assert data.startswith(seen)
    rest = data[len(seen):]
    assert rest == b"" or (rest[0] == 0xF0 and decoder.pending)


@settings(max_examples=300)
@given(garbage, payloads, garbage, st.lists(st.integers(0, 200), max_size=4))
def test_a_valid_frame_embedded_in_garbage_is_found(before, payload, after, cuts):
    items = []
    decoder = FrameDecoder()
    for chunk in split(before + frame(payload) + after, cuts):
        items += decoder.feed(chunk)
    assert (payload[0], payload[1], payload[2:]) in packets(items)


@settings(max_examples=300)
@given(payloads, payloads, st.integers(0, 10_000))
def test_a_frame_with_one_byte_dropped_is_rejected_and_the_next_one_found(first, second, where):
    broken = frame(first)
    lost = where % len(broken)
    items = feed_all([broken[:lost] + broken[lost + 1:] + frame(second)])
    assert packets(items) == [(second[0], second[1], second[2:])]
    assert any(isinstance(i, (BadFrame, Garbage)) for i in items)
