# The hand under FES (paper section 3.1, Figures 6-8, eq. 15): the flexor (FPL) and extensor (EDC)
# electrode arrays, each on one stimulator channel whose relays connect the pads the matrix scan
# chose, and the simulated hand they move. While `grasp` is on (nonzero) the grasp channel
# stimulates at grasp_current, while `release` is on the release channel at release_current;
# the hand's MCP/PIP angles come out, with their posture error (eq. 15) against the grasp and
# the release posture, the current through every pad and the muscles' fatigue.
#
#   grasp ─► on (20 Hz) ─► level ─► amplitude ─► grasp_array ───┐
#                                                                ├─► model ─► angles ─► grasp_error, release_error
#   release ─► on ─► level ─► amplitude ─► release_array ───────┘
#
# Used by graphs/reach_to_grasp.yaml (the training) and graphs/scan_trial.yaml (one trial of the
# matrix scan, which sets the pads and amplitude of each trial).
graph: hand_fes
rate: 20
frame: 20

params:
  stim_rate: 20                 # Hz: one sample per stimulation pulse
  grasp_pads: [A1, A4, B2, B3, B4, C2]     # flexor pads the grasp channel drives (the scan's)
  grasp_current: 10             # mA
  release_pads: [E3, E4, F2, F3, F4, G1, G2, G3, H2]   # extensor pads the release channel drives
  release_current: 13           # mA
  hand_seed: 1                  # the simulated subject's anatomy (hand_model)
  hand_grasp: {pads: [A1, A4, B2, B3, B4, C2], current: 10}   # hand_model's presets: where the
  hand_release: {pads: [E3, E4, F2, F3, F4, G1, G2, G3, H2], current: 13}   # subject's solutions lie

inputs: [grasp, release]
outputs: [angles, grasp_error, release_error, flexor_currents, extensor_currents, fatigue]

blocks:
  grasp_on:        {type: rate_transition, rate: "${stim_rate}", doc: "when the grasp channel stimulates"}
  grasp_level:     {type: data_type_conversion, dtype: float64}
  grasp_amplitude: {type: gain, gain: "${grasp_current}", doc: "the grasp channel's current, mA"}
  grasp_array:     {type: electrode_array, rows: ABCD, columns: 4, sets: "${grasp_pads}",
                    doc: "the flexor (FPL) array, rows A-D"}
  release_on:        {type: rate_transition, rate: "${stim_rate}"}
  release_level:     {type: data_type_conversion, dtype: float64}
  release_amplitude: {type: gain, gain: "${release_current}"}
  release_array:     {type: electrode_array, rows: EFGH, columns: 4, sets: "${release_pads}",
                      doc: "the extensor (EDC) array, rows E-H"}
  model:   {type: hand_model, seed: "${hand_seed}", grasp: "${hand_grasp}", release: "${hand_release}",
            flexor_rows: ABCD, extensor_rows: EFGH, doc: "the simulated hand"}
  closed:  {type: posture_rms, posture: grasp, doc: "eq. 15 against the grasp posture"}
  opened:  {type: posture_rms, posture: release, doc: "eq. 15 against the release posture"}

wires:
  - grasp -> grasp_on -> grasp_level -> grasp_amplitude -> grasp_array.current
  - release -> release_on -> release_level -> release_amplitude -> release_array.current
  - grasp_array.pads -> model.flexor
  - release_array.pads -> model.extensor
  - model.angles -> closed
  - model.angles -> opened
  - model.angles -> angles
  - closed.rms -> grasp_error
  - opened.rms -> release_error
  - grasp_array.pads -> flexor_currents
  - release_array.pads -> extensor_currents
  - model.fatigue -> fatigue
