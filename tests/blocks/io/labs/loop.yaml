# A lab with an input, for the output and latency tests: what ao0 drives comes back on ai0
# through a first-order lag (x(k+1) = 0.9·x(k) + 0.1·u(k)), and ai1 shows it unfiltered.
graph: loop_lab
rate: 1000
inputs: [ao0]
outputs: [ai0, ai1]
blocks:
  lag:  {type: discrete_transfer_fcn, num: [0.0, 0.1], den: [1.0, -0.9]}
  copy: {type: gain, gain: 1.0}
wires:
  - ao0 -> lag -> ai0
  - ao0 -> copy -> ai1
