# EMG in from a DAQ card's analogue input (emg_source, backend daq): a real subject's EMG, or —
# daq_backend simulated, the default — the card's simulated stand-in running the lab graph
# graphs/lab/emg_subject.yaml. Select it in subsystems/emg_intent_chain.yaml with
# emg_input: emg_in_daq.yaml (graphs/emg_intent_live.yaml: --set emg_input=emg_in_daq.yaml).
# `stim` is not used: the subject receives the stimulation itself.
graph: emg_in_daq
rate: 2000
frame: 20

params:
  emg_rate: 2000
  stim_rate: 20
  seed: 1
  activation: []
  emg_amplitude: 0.5
  coupling: [1.0, 0.6]
  daq_backend: simulated         # or nidaqmx: an NI card (pip install -e '.[daq]')
  daq_device: Dev1
  daq_channel: ai0
  daq_full_scale: 10.0           # V: the card's range that holds the EMG

inputs: [stim]
outputs: [emg]            # sampled EMG (V)

blocks:
  daq:     {type: emg_source, backend: daq, daq_backend: "${daq_backend}", device: "${daq_device}",
            channel: "${daq_channel}", full_scale: "${daq_full_scale}", lab: ../lab/emg_subject.yaml,
            lab_params: {seed: "${seed}", emg_amplitude: "${emg_amplitude}"}}

wires:
  - daq -> emg
