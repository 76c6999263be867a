# EMG in from an amplifier over Lab Streaming Layer (lsl_in): the stream `lsl_name` (and/or
# `lsl_type`), channel `lsl_channel`, at the EMG rate. Select it in subsystems/emg_intent_chain.yaml
# with emg_input: emg_in_lsl.yaml (graphs/emg_intent_live.yaml: --set emg_input=emg_in_lsl.yaml).
# `stim` is not used: the subject receives the stimulation itself.
graph: emg_in_lsl
rate: 2000
frame: 20

params:
  emg_rate: 2000
  stim_rate: 20
  seed: 1
  activation: []
  emg_amplitude: 0.5
  coupling: [1.0, 0.6]
  lsl_name: BioAmp-EMG
  lsl_type: EMG
  lsl_channels: 1                # channels in the stream
  lsl_channel: [1]               # the one to use (1-based, or its label)
  lsl_session: rehabflow         # the LSL SessionID of the lab's streams
  lsl_backend: lsl               # or simulated (seeded noise, no network)

inputs: [stim]
outputs: [emg]            # sampled EMG (V)

blocks:
  amp:     {type: lsl_in, name: "${lsl_name}", stream_type: "${lsl_type}", channels: "${lsl_channels}",
            select: "${lsl_channel}", session_id: "${lsl_session}", backend: "${lsl_backend}",
            late: hold, deadline: 0.002, on_lost: stop}

wires:
  - amp -> emg
