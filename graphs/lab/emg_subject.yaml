# A lab for emg_source's daq backend on a simulated device: a synthetic subject's surface EMG
# at the electrode (emg_synthetic: rest, a ramp to maximum contraction, rest), on the device's
# analogue input ai0, in volts; no stimulation reaches it. A simulated DAQ samples it like the
# card would (range, 16 bits):
#   emg: {type: emg_source, backend: daq, channel: ai0, device: emg, lab: lab/emg_subject.yaml}
graph: emg_subject_lab
rate: 2000

params:
  seed: 1                   # the subject's noise
  emg_amplitude: 0.5        # V RMS in maximum contraction, after the sensor's gain
  activation: [{rest: 1}, {ramp: 1, to: 1}, {max: 1}, {ramp: 1, to: 0}, {rest: 1}]

outputs: [ai0]

blocks:
  stim:    {type: constant, value: [0.0, 0.0], doc: "no stimulation (FPL, EDC currents, mA)"}
  held:    {type: rate_transition, rate: 2000, doc: "held at the EMG rate"}
  subject: {type: emg_synthetic, seed: "${seed}", emg_amplitude: "${emg_amplitude}", activation: "${activation}"}

wires:
  - stim -> held -> subject.stim
  - subject.out -> ai0
