# A lab with no inputs, for the DAQ input blocks' tests: two analogue sensors and an encoder.
#   ai0: a 7 Hz sine of 3 V around 0.5 V; ai1: seeded white noise of variance 4 V² (it also
#   reaches beyond ±5 V, to show clipping); ctr0: an encoder turning at 0.37 lines per sample
#   and back (a sine of 100 lines' amplitude on top of the ramp)
graph: sensors_lab
rate: 1000
params: {seed: 3}
outputs: [ai0, ai1, ctr0]
blocks:
  sine:   {type: sine_wave, amplitude: 3.0, frequency: 7.0, bias: 0.5}
  noise:  {type: white_noise, variance: 4.0, seed: "${seed}"}
  ramp:   {type: ramp, slope: 370.0}
  wobble: {type: sine_wave, amplitude: 100.0, frequency: 2.0}
  turn:   {type: sum, signs: "++"}
wires:
  - sine -> ai0
  - noise -> ai1
  - ramp -> turn.in1
  - wobble -> turn.in2
  - turn -> ctr0
