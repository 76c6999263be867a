"""The Hasomed Rehastim2 stimulator over ScienceMode2: the protocol codec (codec), a serial link
for the PC side (link) and a device emulator on a pseudo-terminal (emulator)."""
