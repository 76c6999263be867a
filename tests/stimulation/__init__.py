"""Tests of the Rehastim2 stimulator: the ScienceMode2 codec, the device emulator, the link."""
