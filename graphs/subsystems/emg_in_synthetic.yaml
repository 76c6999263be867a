# EMG in, simulated: a synthetic subject's surface EMG (emg_synthetic), contaminated by the
# artifacts and M-waves of the stimulation it receives on `stim`, sampled like a DAQ card would
# (emg_source, backend synthetic). The default EMG input of subsystems/emg_intent_chain.yaml; the
# others are emg_in_daq.yaml (a DAQ card) and emg_in_lsl.yaml (an amplifier over LSL).
#
#   stim ─► hold ─► subject ─► daq ─► emg
graph: emg_in_synthetic
rate: 2000
frame: 20

params:
  emg_rate: 2000          # Hz: the EMG rate
  stim_rate: 20           # Hz: the stimulation frequency (the artifacts' period)
  seed: 1                 # the synthetic subject's noise
  activation: [{rest: 2}, {ramp: 1, to: 1}, {max: 2}, {ramp: 1, to: 0}, {rest: 2}]
  emg_amplitude: 0.5      # V RMS of the voluntary EMG in maximum contraction
  coupling: [1.0, 0.6]    # how much of each array's stimulation [FPL, EDC] reaches the electrode

inputs: [stim]            # the stimulator command [FPL, EDC] in mA, at the pulse rate
outputs: [emg]            # sampled EMG (V); the subject's true intent is subject.activation

blocks:
  hold:    {type: rate_transition, rate: ${emg_rate}, doc: "the stimulator command, held at the EMG rate"}
  subject: {type: emg_synthetic, seed: ${seed}, activation: ${activation}, emg_amplitude: ${emg_amplitude},
            coupling: ${coupling}, stim_rate: ${stim_rate}}
  daq:     {type: emg_source, backend: synthetic, doc: "EMG sampling: ±10 V, 16 bit"}

wires:
  - stim -> hold -> subject.stim
  - subject.out -> daq -> emg
