# expect: unknown view key 'signal'
# expect: did you mean 'signals'?
# expect: view 'env' needs signals: a list of block.port
# expect: view 'env': window must be a number of seconds > 0, got -2
# at: 13:3
# errors: 3
graph: view_keys
rate: 1000
blocks:
  src: {type: sine_wave}
wires: []
views:
  env:
    signal: [src.out]
    window: -2
