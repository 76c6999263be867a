"""The Hasomed Rehastim2 stimulator over ScienceMode2: the `rehastim2` sink block (sink), the
thread that drives the device and stops it (stimulator), the protocol codec (framing, codec), a
serial link for the PC side (link) and a device emulator on a pseudo-terminal (device,
emulator)."""
