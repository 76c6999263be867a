"""The emulated Rehastim2's state machine on its own clock (time passed in, no pty): the answers
and their codes, the watchdog, the stimulation modes, the options the fact sheet leaves open,
and the pulses it delivers — their times worked out here from t1, t2, the 1.5 ms slots and n."""
import pytest

from blocks.io.rehastim2.codec import (
    ChannelEntry, GetStimulationMode, GetStimulationModeAck, Init, InitAck, InitChannelListMode,
    InitChannelListModeAck, SinglePulse, SinglePulseAck, StartChannelListMode,
    StartChannelListModeAck, StimulationError, StopChannelListMode, StopChannelListModeAck,
    UnknownCommand, Watchdog, decode, encode)
from blocks.io.rehastim2.device import DeviceOptions, Rehastim2Device
from blocks.io.rehastim2.framing import frame

DELAY = 0.010


class Bench:
    """A device and its clock: send packets at given times, collect what it sends."""

    def __init__(self, **options):
        self.device = Rehastim2Device(DeviceOptions(answer_delay=DELAY, **options))
        self.number = 0

    def out(self, t):
        """What the device sends by t, decoded."""
        return [decode(o.wire) for o in self.device.advance(t)]

    def send(self, packet, t, number=None):
        if number is None:
            number, self.number = self.number, (self.number + 1) % 256
        self.device.receive(encode(packet, number), t)
        return number

    def ask(self, packet, t):
        """Send a command at t; its answer (sent DELAY later)."""
        number = self.send(packet, t)
        (answer,) = self.out(t + DELAY)
        assert answer.number == number
        return answer.packet

    def connect(self, t=0.0):
        (init,) = self.out(t)
        assert isinstance(init.packet, Init)
        self.device.receive(encode(InitAck(result=0), init.number), t + 0.001)
        assert self.device.connected
        return self


def started(bench, t, channels, entries, main_code=98, inter_pulse_code=17, **init):
    assert bench.ask(InitChannelListMode(active_channels=channels, main_code=main_code,
                                         inter_pulse_code=inter_pulse_code, **init), t) == InitChannelListModeAck(result=0)
    assert bench.ask(StartChannelListMode(entries=entries), t + 0.05) == StartChannelListModeAck(result=0)
    return t + 0.05


def test_init_every_500_ms_with_its_own_counter_until_answered():
    bench = Bench()
    inits = [(t, bench.out(t)) for t in (0.0, 0.2, 0.5, 0.9, 1.0, 1.5)]
    assert [(t, [(n.number, n.packet) for n in out]) for t, out in inits] == [
        (0.0, [(0, Init(version=1))]), (0.2, []), (0.5, [(1, Init(version=1))]), (0.9, []),
        (1.0, [(2, Init(version=1))]), (1.5, [(3, Init(version=1))])]
    bench.device.receive(encode(InitAck(result=0), 3), 1.6)
    assert bench.device.connected and bench.out(2.5) == []


def test_the_init_counter_wraps():
    bench = Bench()
    numbers = [n.number for i in range(258) for n in bench.out(i * 0.5)]
    assert numbers[254:] == [254, 255, 0, 1]


def test_commands_before_the_init_ack_are_ignored():
    bench = Bench()
    bench.out(0.0)
    bench.send(GetStimulationMode(), 0.1)
    assert bench.out(0.3) == [] and not bench.device.connected
    assert bench.device.received[-1].problem == "ignored: not connected"


def test_an_init_ack_refusing_the_version_does_not_connect():
    bench = Bench()
    (init,) = bench.out(0.0)
    bench.device.receive(encode(InitAck(result=-5), init.number), 0.01)
    assert not bench.device.connected and [n.packet for n in bench.out(0.5)] == [Init(version=1)]


def test_stimulation_modes_and_their_acks():
    bench = Bench().connect()
    mode = lambda t: bench.ask(GetStimulationMode(), t)
    assert mode(0.1) == GetStimulationModeAck(result=0, mode=0)
    assert bench.ask(InitChannelListMode(active_channels=[1], main_code=98), 0.2) == InitChannelListModeAck(result=0)
    assert mode(0.3) == GetStimulationModeAck(result=0, mode=1)
    assert bench.ask(StartChannelListMode(entries=[ChannelEntry(width_us=100, current_ma=10)]), 0.4).result == 0
    assert mode(0.5) == GetStimulationModeAck(result=0, mode=2)
    assert bench.ask(StartChannelListMode(entries=[ChannelEntry(width_us=100, current_ma=12)]), 0.6).result == 0
    assert bench.ask(StopChannelListMode(), 0.7) == StopChannelListModeAck(result=0)
    assert mode(0.8) == GetStimulationModeAck(result=0, mode=0)


@pytest.mark.parametrize("setup, packet, result", [
    ([], StartChannelListMode(entries=[ChannelEntry()]), -3),                        # start mode
    ([InitChannelListMode(active_channels=[1], main_code=98)],
     InitChannelListMode(active_channels=[1], main_code=98), -3),                    # initialized
    ([InitChannelListMode(active_channels=[1], main_code=98)], SinglePulse(channel=1, width_us=100, current_ma=5), -3),
    ([InitChannelListMode(active_channels=[1, 2], main_code=98)],
     StartChannelListMode(entries=[ChannelEntry()]), -2),                            # one entry for two channels
    ([InitChannelListMode(active_channels=[1], main_code=14, inter_pulse_code=13)],
     StartChannelListMode(entries=[ChannelEntry(mode=1)]), -2),                      # t1 8 ms < 2 · t2 8 ms
    ([], InitChannelListMode(active_channels=[], main_code=98), -2),                 # empty list (default: reject)
    ([], SinglePulse(channel=8, width_us=500, current_ma=130), 0),
])
def test_ack_codes(setup, packet, result):
    bench = Bench().connect()
    for i, command in enumerate(setup):
        assert bench.ask(command, 0.1 + 0.1 * i).result == 0
    assert bench.ask(packet, 1.0).result == result


def test_parameter_errors_in_the_bytes_get_minus_2():
    bench = Bench().connect()
    bench.device.receive(frame(bytes([41, 30]) + bytes(6)), 0.05)      # 6 of 7 bytes
    assert bench.out(0.05 + DELAY) == [(41, InitChannelListModeAck(result=-2))]
    bench.ask(InitChannelListMode(active_channels=[1], main_code=98), 0.1)
    for t, data in ((0.2, bytes([0, 0x01, 0xF5, 10])),        # 501 µs
                    (0.3, bytes([3, 0, 100, 10])),            # mode 3
                    (0.4, bytes([0, 0, 100, 131])),           # 131 mA
                    (0.5, bytes([0, 0, 100]))):               # 3 bytes
        bench.device.receive(frame(bytes([40, 32]) + data), t)
        assert bench.out(t + DELAY) == [(40, StartChannelListModeAck(result=-2))]
    assert bench.device.mode == 1


def test_a_transfer_error_is_answered_with_minus_1_and_the_packet_number():
    bench = Bench().connect()
    wire = bytearray(encode(InitChannelListMode(active_channels=[1], main_code=98), 77))
    wire[2] ^= 0x40
    bench.device.receive(bytes(wire), 0.1)
    assert bench.out(0.2) == [(77, InitChannelListModeAck(result=-1))]
    wire = encode(InitChannelListMode(active_channels=[1], main_code=98), 78)
    bench.device.receive(wire[:9] + wire[10:], 0.3)               # a lost byte: bad length
    assert bench.out(0.4) == [(78, InitChannelListModeAck(result=-1))]
    wire = encode(GetStimulationMode(), 79)
    bench.device.receive(wire[:6] + wire[7:], 0.5)                # the command byte lost: no answer
    assert bench.out(0.6) == [] and bench.device.received[-1].number == 79
    assert bench.device.mode == 0


def test_busy_while_an_answer_is_still_to_go_out():
    bench = Bench().connect()
    first = bench.send(GetStimulationMode(), 0.100)
    second = bench.send(InitChannelListMode(active_channels=[1], main_code=98), 0.105)
    assert bench.out(0.2) == [(first, GetStimulationModeAck(result=0, mode=0)),
                              (second, InitChannelListModeAck(result=-8))]
    assert bench.device.mode == 0                                 # the busy command was not carried out


def test_unknown_commands():
    bench = Bench().connect()
    bench.device.receive(frame(bytes([5, 99])), 0.1)
    bench.device.receive(frame(bytes([6, 11, 0, 0])), 0.2)        # an ack is no command for the device
    assert bench.out(0.3) == [(5, UnknownCommand(command=99)), (6, UnknownCommand(command=11))]


def test_watchdog_packets_get_no_answer_and_keep_the_connection():
    bench = Bench().connect()
    for i in range(1, 8):
        bench.send(Watchdog(), 0.001 + 1.1 * i)
    assert bench.out(8.0) == [] and bench.device.connected
    assert bench.device.keepalive_gaps == pytest.approx([1.1] * 7)


def test_watchdog_timeout_stops_resets_and_sends_init_again():
    bench = Bench().connect()
    start = started(bench, 0.1, [1], [ChannelEntry(width_us=200, current_ma=20)], main_code=64)  # t1 33 ms
    last_valid = start                                              # the StartChannelListMode
    outs = [(i / 100, n) for i in range(int(start * 100) + 1, 500) for n in bench.out(i / 100)]
    expiry = last_valid + 1.2
    # Init at the expiry, then every 0.5 s, from the device's counter (its first Init was 0)
    assert [(n.number, n.packet) for _, n in outs] == [(k + 1, Init(version=1)) for k in range(8)]
    for k, (t, _) in enumerate(outs):          # the first clock step at or after each due time
        assert expiry + 0.5 * k <= t < expiry + 0.5 * k + 0.0100001
    assert not bench.device.connected and bench.device.mode == 0
    assert bench.device.watchdog_timeouts == [pytest.approx(expiry)]
    assert max(p.t for p in bench.device.pulses) < expiry
    assert len(bench.device.pulses) == 37                          # periods at start + k·33 ms, k = 0…36
    events = [what for _, what in bench.device.events]
    assert events[-3:] == ["stimulation started", "watchdog timeout: no valid packet for 1.2 s", "disconnected"]


def test_pulses_every_t1_in_slots_with_doublets_and_triplets_t2_apart():
    bench = Bench().connect()
    t0 = started(bench, 0.1, [2, 5, 7], [ChannelEntry(mode=0, width_us=100, current_ma=10),
                                         ChannelEntry(mode=1, width_us=200, current_ma=20),
                                         ChannelEntry(mode=2, width_us=300, current_ma=30)],
                 main_code=98, inter_pulse_code=17)                  # t1 = 50 ms, t2 = 10 ms
    bench.out(t0 + 0.12)
    expected = []
    for k in range(3):                                              # periods at t0, t0 + 50, t0 + 100 ms
        base = t0 + k * 0.050
        expected += [(base, 2, 100, 10, 0, 0),
                     (base + 0.0015, 5, 200, 20, 1, 0), (base + 0.0015 + 0.010, 5, 200, 20, 1, 1),
                     (base + 0.0030, 7, 300, 30, 2, 0), (base + 0.0030 + 0.010, 7, 300, 30, 2, 1),
                     (base + 0.0030 + 0.020, 7, 300, 30, 2, 2)]
    expected = sorted(e for e in expected if e[0] <= t0 + 0.12)
    got = [(p.t, p.channel, p.width_us, p.current_ma, p.mode, p.repeat) for p in bench.device.pulses]
    assert [g[1:] for g in got] == [e[1:] for e in expected]
    assert [g[0] for g in got] == pytest.approx([e[0] for e in expected], abs=1e-9)


def test_an_update_changes_the_next_period_and_a_stop_cancels_what_is_not_due():
    bench = Bench().connect()
    t0 = started(bench, 0.1, [1, 2], [ChannelEntry(width_us=100, current_ma=10)] * 2)
    bench.ask(StartChannelListMode(entries=[ChannelEntry(width_us=150, current_ma=15)] * 2), t0 + 0.020)
    bench.ask(StopChannelListMode(), t0 + 0.1008)                 # after ch 1 of the third period, before ch 2
    bench.out(t0 + 0.5)
    got = [(round(p.t - t0, 6), p.channel, p.current_ma) for p in bench.device.pulses]
    assert got == [(0.0, 1, 10), (0.0015, 2, 10), (0.05, 1, 15), (0.0515, 2, 15), (0.1, 1, 15)]


def test_low_frequency_channels_fire_every_n_plus_1_periods():
    bench = Bench().connect()
    t0 = started(bench, 0.1, [1, 3], [ChannelEntry(width_us=100, current_ma=10)] * 2,
                 main_code=38, low_frequency_channels=[3], low_frequency_factor=2)   # t1 = 20 ms, n = 2
    bench.out(t0 + 0.139)
    ch1 = [round(p.t - t0, 6) for p in bench.device.pulses if p.channel == 1]
    ch3 = [round(p.t - t0, 6) for p in bench.device.pulses if p.channel == 3]
    assert ch1 == [0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.12]
    assert ch3 == [0.0015, 0.0615, 0.1215]                           # periods 0, 3, 6: the slot stays 1.5 ms


def test_one_shot_mode_runs_the_list_once_per_update():
    bench = Bench().connect()
    t0 = started(bench, 0.1, [1], [ChannelEntry(mode=1, width_us=100, current_ma=10)], main_code=0)
    bench.send(StartChannelListMode(entries=[ChannelEntry(width_us=120, current_ma=12)]), t0 + 0.3)
    bench.out(t0 + 1.0)
    got = [(round(p.t - t0, 6), p.current_ma, p.repeat) for p in bench.device.pulses]
    assert got == [(0.0, 10, 0), (0.01, 10, 1), (0.3, 12, 0)]


def test_single_pulse_in_start_mode_and_short_widths_raised_to_20_us():
    bench = Bench().connect()
    assert bench.ask(SinglePulse(channel=4, width_us=5, current_ma=7), 0.1) == SinglePulseAck(result=0)
    (pulse,) = bench.device.pulses
    assert (pulse.t, pulse.channel, pulse.width_us, pulse.current_ma, pulse.source) == (0.1, 4, 20, 7, "single")
    started(bench, 0.2, [1], [ChannelEntry(width_us=0, current_ma=5)])
    bench.out(0.3)
    assert bench.device.pulses[-1].width_us == 20


def test_short_intervals_clamped_or_rejected():
    clamp = Bench().connect()
    t0 = started(clamp, 0.1, [1], [ChannelEntry(width_us=100, current_ma=5)], main_code=2, inter_pulse_code=0)
    clamp.out(t0 + 0.017)
    assert [round(p.t - t0, 6) for p in clamp.device.pulses] == [0.0, 0.008, 0.016]   # t1 raised to 8 ms
    reject = Bench(short_intervals="reject").connect()
    assert reject.ask(InitChannelListMode(active_channels=[1], main_code=98, inter_pulse_code=12), 0.1).result == -2
    assert reject.ask(InitChannelListMode(active_channels=[1], main_code=13, inter_pulse_code=13), 0.2).result == -2
    assert reject.ask(InitChannelListMode(active_channels=[1], main_code=14, inter_pulse_code=13), 0.3).result == 0


def test_options_empty_list_reinit_before_connect_and_init_ack_number():
    empty = Bench(empty_channel_list="accept").connect()
    assert empty.ask(InitChannelListMode(active_channels=[], main_code=98), 0.1).result == 0
    assert empty.ask(StartChannelListMode(entries=[]), 0.2).result == 0
    reinit = Bench(allow_reinit=True).connect()
    started(reinit, 0.1, [1], [ChannelEntry(width_us=100, current_ma=5)])
    assert reinit.ask(InitChannelListMode(active_channels=[2], main_code=98), 0.3).result == 0
    assert reinit.device.mode == 1 and max(p.t for p in reinit.device.pulses) <= 0.3
    early = Bench(answer_before_connect=True)
    early.out(0.0)
    assert early.ask(GetStimulationMode(), 0.1) == GetStimulationModeAck(result=0, mode=0)
    strict = Bench(check_init_ack_number=True)
    (init,) = strict.out(0.0)
    strict.device.receive(encode(InitAck(result=0), (init.number + 1) % 256), 0.01)
    assert not strict.device.connected
    strict.device.receive(encode(InitAck(result=0), init.number), 0.02)
    assert strict.device.connected


@pytest.mark.parametrize("error", [-1, -2, -3])
def test_a_stimulation_error_stops_and_is_sent_with_the_device_counter(error):
    bench = Bench().connect()
    t0 = started(bench, 0.1, [1], [ChannelEntry(width_us=100, current_ma=5)])
    bench.device.stimulation_error(t0 + 0.07, error)
    (sent,) = bench.out(t0 + 0.07)
    assert sent == (1, StimulationError(error=error))             # the device's counter: Init was 0
    assert bench.device.mode == 0 and [round(p.t - t0, 6) for p in bench.device.pulses] == [0.0, 0.05]
    assert bench.ask(StartChannelListMode(entries=[ChannelEntry()]), t0 + 0.1).result == -3


def test_a_restart_disconnects_and_sends_init_at_once():
    bench = Bench().connect()
    started(bench, 0.1, [1], [ChannelEntry(width_us=100, current_ma=5)])
    bench.device.restart(0.4)
    assert [n.packet for n in bench.out(0.4)] == [Init(version=1)]
    assert not bench.device.connected and bench.device.mode == 0
    assert max(p.t for p in bench.device.pulses) <= 0.4


def test_dropped_answers_are_not_sent_but_the_command_is_carried_out():
    bench = Bench().connect()
    bench.device.drop_answers = 1
    bench.send(InitChannelListMode(active_channels=[1], main_code=98), 0.1)
    assert bench.out(0.2) == [] and bench.device.mode == 1
    assert bench.ask(GetStimulationMode(), 0.3) == GetStimulationModeAck(result=0, mode=1)
