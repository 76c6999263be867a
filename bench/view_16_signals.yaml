# The viewing benchmark's session (bench/view_bench.py): 16 signals at 2 kHz, all in the view.
graph: view_16_signals
rate: 2000
frame: 20
duration: 60.0
blocks:
  s1: {type: sine_wave, frequency: 1.0}
  s2: {type: sine_wave, frequency: 3.0}
  s3: {type: sine_wave, frequency: 7.0}
  s4: {type: sine_wave, frequency: 13.0}
  n1: {type: white_noise, seed: 1, variance: 0.01}
  n2: {type: white_noise, seed: 2, variance: 0.01}
  n3: {type: white_noise, seed: 3, variance: 0.01}
  n4: {type: white_noise, seed: 4, variance: 0.01}
  m1: {type: sum, signs: "++"}
  m2: {type: sum, signs: "++"}
  m3: {type: sum, signs: "++"}
  m4: {type: sum, signs: "++"}
  f1: {type: butter_lowpass, cutoff: 20.0, order: 2}
  f2: {type: butter_lowpass, cutoff: 20.0, order: 2}
  f3: {type: butter_lowpass, cutoff: 20.0, order: 2}
  f4: {type: butter_lowpass, cutoff: 20.0, order: 2}
wires:
  - s1 -> m1.in1
  - n1 -> m1.in2
  - s2 -> m2.in1
  - n2 -> m2.in2
  - s3 -> m3.in1
  - n3 -> m3.in2
  - s4 -> m4.in1
  - n4 -> m4.in2
  - m1 -> f1
  - m2 -> f2
  - m3 -> f3
  - m4 -> f4
views:
  sources: {signals: [s1, s2, s3, s4]}
  noise:   {signals: [n1, n2, n3, n4], window: 2}
  mixed:   {signals: [m1, m2, m3, m4], window: 5}
  filtered: {signals: [f1, f2, f3, f4]}
