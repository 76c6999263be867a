# expect: view 'env': unknown plot kind 'line'
# expect: did you mean 'lines'?
# at: 11:15
# allowed: lines, points, events, text, trials
graph: view_kind
rate: 1000
blocks:
  src: {type: sine_wave}
wires: []
views:
  env: {plot: line, signals: [src.out]}
