# expect: view 'filtered' shows 'lp.outt', but block 'lp' (butter_lowpass) has no output 'outt'
# expect: did you mean 'out'?
# at: 14:24
# block: lp
# port: outt
graph: view_port
rate: 1000
blocks:
  src: {type: sine_wave}
  lp:  {type: butter_lowpass, cutoff: 10.0}
wires:
  - src -> lp
views:
  filtered: {signals: [lp.outt]}
