# expect: live.overrun must be count, warn or stop, got 'skip'
# at: 8:34
# allowed: count, warn, stop
graph: overrun_policy
rate: 1000
frame: 10
# a live run never skips a frame: what an overrun does is count, warn or stop
live: {deadline_ms: 20, overrun: skip}
blocks:
  wave: {type: sine_wave, frequency: 1.0}
  lp:   {type: butter_lowpass, cutoff: 20.0}
wires:
  - wave -> lp
