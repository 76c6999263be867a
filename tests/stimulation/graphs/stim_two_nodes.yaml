# stim_loop.yaml split in two nodes over zenoh: the source (the sine) and the stimulator, whose
# inputs come from the other process (the tests kill or stop that process).
graph: stim_two_nodes
rate: 1000
frame: 10
duration: 6.0

params:
  port: ""
  stale_after: 0.1

live:
  deadline_ms: 20        # an input frame later than this is held (and counts as stale)

nodes:
  source: [wave, both]
  stim: [stimulator]

blocks:
  wave: {type: sine_wave, amplitude: 10, bias: 10, frequency: 0.5, phase: -1.5707963, rate: 20}
  both: {type: mux}
  stimulator:
    type: rehastim2
    port: ${port}
    channels: [1, 2]
    pulse_width: 200
    stale_after: ${stale_after}
    envelope: {max_current: 15, max_pulse_width: 300, frequency: [10, 50], max_charge: 4,
               max_step: 2, max_on: 30, on_violation: clamp}

wires:
  - wave -> both.in1
  - wave -> both.in2
  - both -> stimulator.current
