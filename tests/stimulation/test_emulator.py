"""The Rehastim2 emulator on a real pseudo-terminal, driven with serial bytes through pyserial at
460800 8E1: a client written here from the protocol document (its own framing, stuffing and
CRC, not the codec's) for the handshake and an update, the codec's link for the rest; every
fault; the pulse log, the measurements and the JSON-lines recording."""
import json
import time

import pytest
import serial

from blocks.io.rehastim2.codec import (ChannelEntry, GetStimulationMode, InitChannelListMode,
                                       StartChannelListMode, StimulationError, StopChannelListMode)
from blocks.io.rehastim2.emulator import LOG_FORMAT, load_log
from blocks.io.rehastim2.link import DeviceDisconnected, NoAnswer, PortLost, Rehastim2Link


class DocumentClient:
    """The PC side as the document describes it, in a few lines: frames are F0, 81, CRC^55, 81,
    length^55, the stuffed bytes (F0 0F 81 → 81, b^55), 0F; CRC-8 with polynomial 0x07 over the
    stuffed bytes."""

    def __init__(self, port):
        self.serial = serial.Serial(port, 460800, bytesize=8, parity="E", stopbits=1, rtscts=False,
                                    xonxoff=False, timeout=0.01)
        self.buffer = b""

    @staticmethod
    def crc(data):
        crc = 0
        for byte in data:
            for bit in range(7, -1, -1):                 # MSB first, one bit at a time
                top = (crc >> 7) ^ (byte >> bit & 1)
                crc = (crc << 1) & 0xFF
                if top:
                    crc ^= 0x07
        return crc

    @classmethod
    def frame(cls, payload):
        stuffed = b"".join(bytes([0x81, b ^ 0x55]) if b in (0xF0, 0x0F, 0x81) else bytes([b]) for b in payload)
        return bytes([0xF0, 0x81, cls.crc(stuffed) ^ 0x55, 0x81, len(stuffed) ^ 0x55]) + stuffed + b"\x0f"

    def send(self, *payload):
        self.serial.write(self.frame(bytes(payload)))

    def receive(self, timeout=2.0):
        """The next frame's un-stuffed payload (number, command, data...), checked."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.buffer += self.serial.read(max(1, self.serial.in_waiting))
            start = self.buffer.find(b"\xf0")
            if start < 0:
                continue
            end, i = None, start + 1
            while i < len(self.buffer):                  # the byte after 81 is never the stop byte
                if self.buffer[i] == 0x81:
                    i += 2
                    continue
                if self.buffer[i] == 0x0F:
                    end = i
                    break
                i += 1
            if end is None:
                continue
            body, self.buffer = self.buffer[start + 1:end], self.buffer[end + 1:]
            assert body[0] == 0x81 and body[2] == 0x81
            stuffed = body[4:]
            assert body[3] ^ 0x55 == len(stuffed) and body[1] ^ 0x55 == self.crc(stuffed)
            payload, escaped = [], False
            for b in stuffed:
                if escaped:
                    payload.append(b ^ 0x55)
                    escaped = False
                elif b == 0x81:
                    escaped = True
                else:
                    payload.append(b)
            return bytes(payload)
        raise AssertionError("no frame from the device")


def test_handshake_and_an_update_with_a_client_written_from_the_document(rehastim2):
    client = DocumentClient(rehastim2.port)
    init = client.receive()
    assert init[1:] == bytes([1, 1])                      # Init, version 1
    client.send(init[0], 2, 0)                            # InitAck, echoing its number, result 0
    client.send(0, 10)                                    # GetStimulationMode
    assert client.receive() == bytes([0, 11, 0, 0])       # ok, start mode
    # InitChannelListMode: n 0, channels 1 and 2 (03), no low-frequency, t2 code 17, t1 code 98 (20 Hz)
    client.send(1, 30, 0, 0x03, 0, 17, 0, 98, 0)
    assert client.receive() == bytes([1, 31, 0])
    # StartChannelListMode: ch 1 single 250 µs 15 mA, ch 2 doublet 300 µs 129 mA (81: escaped)
    client.send(2, 32, 0, 0x00, 0xFA, 15, 1, 0x01, 0x2C, 0x81)
    assert client.receive() == bytes([2, 33, 0])
    client.send(3, 10)
    assert client.receive() == bytes([3, 11, 0, 2])       # started
    assert rehastim2.wait_until(lambda d: len(d.pulses) >= 6)
    client.send(4, 34)
    assert client.receive() == bytes([4, 35, 0])
    pulses = rehastim2.pulses()
    assert {(p.channel, p.width_us, p.current_ma, p.mode) for p in pulses} == {(1, 250, 15, 0), (2, 300, 129, 1)}
    first = pulses[0].t
    assert [(p.channel, p.repeat, round(p.t - first, 6)) for p in pulses[:3]] == [
        (1, 0, 0.0), (2, 0, 0.0015), (2, 1, 0.0115)]      # slot 1.5 ms, t2 = 1.5 + 8.5 ms
    assert all(p.t <= rehastim2.stop_times()[0] for p in pulses)
    client.serial.close()


def test_init_repeats_every_500_ms_with_the_device_counter(rehastim2):
    client = DocumentClient(rehastim2.port)
    numbers = [client.receive()[0] for _ in range(3)]
    assert numbers[1] == (numbers[0] + 1) % 256 and numbers[2] == (numbers[1] + 1) % 256
    inits = [r for r in rehastim2.sent() if r.problem is None]
    for k, record in enumerate(inits):
        assert record.t >= 0.5 * k                        # sent when due, never early
    client.serial.close()


def connected(emulator, **kwargs):
    link = Rehastim2Link.open(emulator.port)
    assert link.connect(**kwargs) == 0
    return link


def start(link, channels=(1,), current=10):
    assert link.request(InitChannelListMode(active_channels=channels, main_code=98)).ok
    entries = [ChannelEntry(width_us=200, current_ma=current)] * len(channels)
    assert link.request(StartChannelListMode(entries=entries)).ok


def test_measurements_updates_keepalive_gaps_and_stops(rehastim2):
    link = connected(rehastim2)
    start(link)
    for current in range(11, 16):
        time.sleep(0.02)
        assert link.request(StartChannelListMode(entries=[ChannelEntry(width_us=200, current_ma=current)])).ok
    link.keep_alive()
    assert link.request(StopChannelListMode()).ok
    updates, gaps, stops = rehastim2.update_times(), rehastim2.keepalive_gaps(), rehastim2.stop_times()
    assert len(updates) == 6 and updates == sorted(updates)
    assert len(gaps) == 1 + 1 + 6 + 1 + 1                 # GetStimulationMode, Init list, 6 updates, Watchdog, Stop
    assert len(stops) == 1 and stops[0] > updates[-1]
    received = [r.t for r in rehastim2.received() if r.packet is not None][-len(gaps) - 1:]
    assert gaps == pytest.approx([b - a for a, b in zip(received, received[1:])])
    link.close()


def test_the_link_sends_no_keep_alive_so_the_device_watchdog_stops_stimulation(rehastim2):
    link = connected(rehastim2)
    start(link)
    assert rehastim2.wait_until(lambda d: not d.connected, timeout=3.0)
    (expiry,) = rehastim2.watchdog_timeouts()
    assert rehastim2.mode == 0 and max(p.t for p in rehastim2.pulses()) < expiry
    assert expiry == pytest.approx(rehastim2.update_times()[-1] + 1.2)
    with pytest.raises(DeviceDisconnected):              # the Init that follows tells the link
        for _ in range(100):
            link.request(GetStimulationMode(), timeout=0.05)
    assert link.connect() == 0                            # and it can connect again
    link.close()


@pytest.mark.parametrize("fault, error", [("electrode_error", -2), ("emergency_switch", -1), ("module_error", -3)])
def test_stimulation_errors_stop_and_reach_the_link(rehastim2, fault, error):
    link = connected(rehastim2)
    start(link)
    assert rehastim2.wait_until(lambda d: len(d.pulses) >= 2)
    getattr(rehastim2, fault)()
    assert rehastim2.mode == 0
    deadline = time.monotonic() + 1.0
    got = []
    while not got and time.monotonic() < deadline:
        got = link.unsolicited()
    assert [n.packet for n in got] == [StimulationError(error=error)]
    assert link.request(GetStimulationMode()).mode == 0
    assert link.request(StartChannelListMode(entries=[ChannelEntry()])).result == -3
    t_fault = next(t for t, what in rehastim2.events() if what.startswith("fault"))
    assert all(p.t <= t_fault for p in rehastim2.pulses())
    link.close()


def test_no_answer_then_answers_again(rehastim2):
    link = connected(rehastim2)
    rehastim2.drop_answers(1)
    with pytest.raises(NoAnswer, match="no InitChannelListModeAck to packet 1 within 0.1 s"):
        link.request(InitChannelListMode(active_channels=[1], main_code=98))
    assert rehastim2.mode == 1                            # carried out, only the answer lost
    assert link.request(GetStimulationMode()).mode == 1
    link.close()


def test_delayed_answers_and_busy(rehastim2):
    link = connected(rehastim2)
    rehastim2.set_answer_delay(0.3)
    with pytest.raises(NoAnswer):
        link.request(GetStimulationMode())                # 0.1 s is the document's response time
    # sent before the late answer went out: −8, not carried out
    assert link.request(InitChannelListMode(active_channels=[1], main_code=98), timeout=1.0).result == -8
    assert link.stale_answers == 1 and rehastim2.mode == 0
    assert link.request(GetStimulationMode(), timeout=1.0).mode == 0
    link.close()


def test_garbage_a_dropped_byte_and_a_corrupt_checksum_cost_one_answer_each(rehastim2):
    link = connected(rehastim2)
    rehastim2.send_garbage(bytes([0x00, 0x0F, 0x81, 0xF0, 0x33]))
    assert link.request(GetStimulationMode()).mode == 0  # the garbage's bare F0 is dropped by the answer's
    for fault in (rehastim2.drop_byte, rehastim2.corrupt_checksum):
        fault()
        with pytest.raises(NoAnswer):
            link.request(GetStimulationMode())
        assert link.request(GetStimulationMode()).mode == 0
    assert link.garbage_bytes >= 3 and link.bad_frames >= 3
    problems = [r.problem for r in rehastim2.sent() if r.problem]
    assert problems == ["garbage (fault)", "byte 5 dropped (fault)", "checksum corrupted (fault)"]
    link.close()


def test_a_restart_sends_init_and_the_link_reconnects(rehastim2):
    link = connected(rehastim2)
    start(link)
    rehastim2.restart()
    assert not rehastim2.connected and rehastim2.mode == 0
    with pytest.raises(DeviceDisconnected):
        link.request(GetStimulationMode(), timeout=0.5)
    assert link.connect() == 0 and rehastim2.connected
    link.close()


def test_unplug_raises_serial_exception_on_the_pc_side(rehastim2):
    raw = serial.Serial(rehastim2.port, 460800, parity="E", timeout=0.5)
    rehastim2.unplug()
    with pytest.raises(serial.SerialException, match="returned no data"):
        for _ in range(10):
            raw.read(100)
    raw.close()


def test_unplug_is_port_lost_for_the_link(rehastim2):
    link = connected(rehastim2)
    rehastim2.unplug()
    with pytest.raises(PortLost, match="is gone"):
        link.request(GetStimulationMode())
    assert not link.connected
    link.close()


def test_a_silent_device_still_stops_on_its_watchdog(rehastim2):
    link = connected(rehastim2)
    start(link)
    rehastim2.go_silent()
    with pytest.raises(NoAnswer):
        link.request(GetStimulationMode())
    assert rehastim2.wait_until(lambda d: d.mode == 0, timeout=3.0)
    assert rehastim2.watchdog_timeouts()
    link.close()


def test_the_recording_holds_every_pulse_packet_and_event(rehastim2, tmp_path):
    link = connected(rehastim2)
    start(link, channels=(1, 2))
    assert rehastim2.wait_until(lambda d: len(d.pulses) >= 4)
    assert link.request(StopChannelListMode()).ok
    link.close()
    pulses, received, sent, events = (rehastim2.pulses(), rehastim2.received(), rehastim2.sent(),
                                      rehastim2.events())
    rehastim2.close()
    log = load_log(tmp_path / "rehastim2.jsonl")
    header = log[0]
    assert (header["kind"], header["format"], header["version"], header["port"]) == ("start", LOG_FORMAT, 1, rehastim2.port)
    assert header["options"]["watchdog_timeout"] == 1.2
    by_kind = lambda kind: [r for r in log if r["kind"] == kind]
    assert [(r["t"], r["channel"], r["width_us"], r["current_ma"]) for r in by_kind("pulse")] == [
        (p.t, p.channel, p.width_us, p.current_ma) for p in pulses]
    assert [bytes.fromhex(r["bytes"]) for r in by_kind("received")] == [r.wire for r in received]
    assert [bytes.fromhex(r["bytes"]) for r in by_kind("sent")] == [r.wire for r in sent]
    assert [(r["t"], r["what"]) for r in by_kind("event")] == events
    assert by_kind("received")[1]["packet"] == "GetStimulationMode()"
    for line in (tmp_path / "rehastim2.jsonl").read_text().splitlines():
        json.loads(line)
