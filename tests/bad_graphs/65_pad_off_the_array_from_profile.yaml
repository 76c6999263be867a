# expect: pad 'E5' is not on the array (4 × 4 pads, A1 … D4)
# expect: used as ${scan_grasp_pads} at
# at: 2:18
# file: sub/scan_profile.yaml
# block: grasp_array
# allowed: one of A1, A2, A3, A4, B1
graph: pad_off_the_array
rate: 20
profile: sub/scan_profile.yaml
blocks:
  current:     {type: constant, value: "${scan_grasp_current}"}
  grasp_array: {type: electrode_array, rows: ABCD, columns: 4, sets: "${scan_grasp_pads}"}
wires:
  - current -> grasp_array.current
