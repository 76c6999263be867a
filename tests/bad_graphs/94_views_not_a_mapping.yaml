# expect: 'views' must be a mapping of view name: {plot: …, signals: […]}
# at: 9:3
graph: view_list
rate: 1000
blocks:
  src: {type: sine_wave}
wires: []
views:
  - src.out
