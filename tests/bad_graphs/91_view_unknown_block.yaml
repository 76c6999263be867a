# expect: view 'raw' shows 'scr.out', but there is no block 'scr'
# expect: did you mean 'src'?
# at: 15:9
graph: view_block
rate: 1000
blocks:
  src: {type: sine_wave}
  lp:  {type: butter_lowpass, cutoff: 10.0}
wires:
  - src -> lp
views:
  raw:
    signals:
      - lp.out
      - scr.out
