# A stimulator on two channels fed a slow sine of 0–20 mA: above the envelope's 15 mA at its top,
# and rising faster than its 2 mA per update, so the envelope works throughout. For the tests
# of tests/stimulation: --set port=… (an emulator's), --set stale_after=….
graph: stim_loop
rate: 1000
frame: 10
duration: 4.0

params:
  port: ""
  stale_after: 0.1

blocks:
  wave: {type: sine_wave, amplitude: 10, bias: 10, frequency: 0.5, phase: -1.5707963, rate: 20}
  both: {type: mux}
  stimulator:
    type: rehastim2
    port: ${port}
    channels: [1, 2]
    labels: [FPL, EDC]
    pulse_width: 200
    stale_after: ${stale_after}
    envelope: {max_current: 15, max_pulse_width: 300, frequency: [10, 50], max_charge: 4,
               max_step: 2, max_on: 30, on_violation: clamp}

wires:
  - wave -> both.in1
  - wave -> both.in2
  - both -> stimulator.current
