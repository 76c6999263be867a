# expect: the pad labels collide: 'A1' is row 1 (A) column 1 and row 3 (A) column 1
# at: 10:42
# block: flexor
# allowed: rows whose labels are all different
graph: array_labels_collide
rate: 20
blocks:
  current: {type: constant, value: 10.0}
  # a row named twice: A1 … A4 would be two pads each
  flexor:  {type: electrode_array, rows: [A, B, A], columns: 4, sets: [A1, B2]}
wires:
  - current -> flexor.current
