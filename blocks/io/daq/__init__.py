"""DAQ devices for the I/O blocks analog_in, counter_in, analog_out and emg_source's daq backend.

`backend` states the one interface every backend implements (and the timing it promises);
`devices` holds the devices open in this process, one per name, shared by the blocks that name
it; `channel_block` is what the DAQ blocks have in common. The backends: `simulated` (a card
whose channels are a lab graph's ports, run by the engine itself: `simulated`, `lab`) and
`nidaqmx` (NI-DAQmx through the `nidaqmx` package: `ni`).
"""
