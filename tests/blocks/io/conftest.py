"""Every DAQ test starts with no device open in the process: a test that opens a block by
hand (not through a run, which always closes what it opened) could leave its device open, and
the next test's blocks of the same name would find it again: close them here.
"""
import pytest

from blocks.io.daq import devices


@pytest.fixture(autouse=True)
def no_device_left_open():
    yield
    for name, device in list(devices.open_devices().items()):
        for user in list(devices._OPEN[name].users):
            user.close()
