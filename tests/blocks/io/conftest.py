"""Every DAQ test starts with no device open in the process.

A run whose block fails to open leaves the blocks opened before it open (the engine's
Session.run opens its nodes outside its try: see test_simulated_device.py's xfail), and their
devices would be found again by the next test's blocks of the same name: close them here.
"""
import pytest

from blocks.io.daq import devices


@pytest.fixture(autouse=True)
def no_device_left_open():
    yield
    for name, device in list(devices.open_devices().items()):
        for user in list(devices._OPEN[name].users):
            user.close()
