"""The PC's serial link against the emulator on a real pty: opening, the handshake, commands and
acks, and the UserErrors for bad input before anything is sent."""
import os
import re
import termios
import threading

import pytest
import serial

from blocks.io.rehastim2.codec import (ChannelEntry, FieldError, GetStimulationMode,
                                       InitChannelListMode, StartChannelListMode, Watchdog)
from blocks.io.rehastim2.link import (SERIAL_SETTINGS, SETTINGS_TEXT, LinkError, Rehastim2Link,
                                      check_channels)
from pipeline.errors import UserError


def test_the_device_settings():
    assert SERIAL_SETTINGS == {"baudrate": 460800, "bytesize": 8, "parity": "E", "stopbits": 1,
                               "rtscts": False, "xonxoff": False, "dsrdtr": False}


def test_connect_command_ack_keep_alive_and_close(rehastim2):
    link = Rehastim2Link.open(rehastim2.port)
    assert (link.serial.baudrate, link.serial.parity, link.serial.exclusive) == (460800, "E", True)
    assert link.connect() == 0 and link.connected
    assert link.request(InitChannelListMode(active_channels=check_channels([2, 1]), main_code=98)).ok
    assert link.request(StartChannelListMode(entries=[ChannelEntry(width_us=200, current_ma=8)] * 2)).ok
    number = link.keep_alive()
    link.close()
    assert rehastim2.wait_until(lambda d: any(isinstance(r.packet, Watchdog) for r in d.received))
    watchdog = next(r for r in rehastim2.received() if isinstance(r.packet, Watchdog))
    assert watchdog.number == number == 3                 # GetStimulationMode 0, Init 1, Start 2
    assert rehastim2.mode == 2


def test_no_thread_of_its_own(rehastim2):
    before = threading.active_count()
    link = Rehastim2Link.open(rehastim2.port)
    link.connect()
    assert threading.active_count() == before
    link.close()


def test_nothing_is_sent_before_the_handshake(rehastim2):
    link = Rehastim2Link.open(rehastim2.port)
    with pytest.raises(LinkError, match="not connected to the Rehastim2 on .*: connect\\(\\) first"):
        link.request(GetStimulationMode())
    with pytest.raises(LinkError):
        link.keep_alive()
    link.close()
    assert rehastim2.received() == []


def test_a_port_that_does_not_exist(tmp_path):
    with pytest.raises(UserError) as info:
        Rehastim2Link.open(str(tmp_path / "ttyUSB9"))
    assert str(info.value).startswith(f"error: serial port {tmp_path / 'ttyUSB9'} does not exist")
    assert "rehabflow emulate rehastim2" in str(info.value)


def test_a_busy_port(rehastim2):
    holder = serial.Serial(rehastim2.port, exclusive=True)
    with pytest.raises(UserError, match=f"serial port {rehastim2.port} is busy: another process holds it"):
        Rehastim2Link.open(rehastim2.port)
    holder.close()
    rehastim2.ready_for_a_client()                        # a pty quirk: see the emulator's docstring
    Rehastim2Link.open(rehastim2.port).close()
    rehastim2.ready_for_a_client()
    with Rehastim2Link.open(rehastim2.port):               # and the link itself holds it exclusively
        with pytest.raises(UserError, match="is busy"):
            Rehastim2Link.open(rehastim2.port)


def test_a_port_that_refuses_even_parity():
    # a bare pty (no emulator to set its speed back) drops parity, and a second client's 8E1,
    # changing nothing else, is refused (EINVAL): as a UART without parity refuses it
    master, slave = os.openpty()
    first = serial.Serial(os.ttyname(slave), 460800, parity="E")
    try:
        serial.Serial(os.ttyname(slave), 460800, parity="E").close()
    except termios.error:
        pass
    else:
        pytest.skip("this kernel lets a pty take 8E1 twice: no refusal to show")
    message = f"serial port {os.ttyname(slave)} refuses {SETTINGS_TEXT}: Invalid argument"
    with pytest.raises(UserError, match=re.escape(message)):
        Rehastim2Link.open(os.ttyname(slave))
    first.close()
    os.close(slave)
    os.close(master)


def test_not_a_serial_port():
    with pytest.raises(UserError, match=f"{os.devnull} is not a serial port"):
        Rehastim2Link.open(os.devnull)


def test_a_device_that_never_answers(make_rehastim2):
    device = make_rehastim2(silent=True)
    link = Rehastim2Link.open(device.port)
    with pytest.raises(UserError, match=f"no Rehastim2 answers on {device.port}: no Init within 0.8 s"):
        link.connect(timeout=0.8)
    link.close()
    assert device.received() == []


def test_wrong_serial_settings_show_as_bytes_that_are_no_frames(make_rehastim2):
    device = make_rehastim2()
    device.garble_output()
    link = Rehastim2Link.open(device.port)
    with pytest.raises(UserError) as info:
        link.connect(timeout=1.2)
    message = str(info.value)
    assert f"bytes arrive on {device.port}, but no ScienceMode2 frame" in message
    assert "460800 baud, 8 data bits, even parity, 1 stop bit (8E1), no flow control" in message
    link.close()
    assert not device.connected


def test_a_channel_the_device_lacks():
    assert check_channels([8, 1, 5]) == (1, 5, 8)
    for bad in ([9], [0], [1, 1], ["1"], [1.0]):
        with pytest.raises(UserError):
            check_channels(bad)
    with pytest.raises(UserError) as info:
        check_channels([9])
    assert str(info.value) == ("error: channel 9: the Rehastim2 has no such channel\n"
                               "   = allowed: 1–8 (1–4 on module A, 5–8 on module B)")
    with pytest.raises(FieldError, match="active_channels channel = 9 is out of range: allowed 1–8"):
        InitChannelListMode(active_channels=[9], main_code=98)
