# Finger angles from a simulated glove (issue 14 part 5): the subject's simulated hand
# (hand_model, as in subsystems/hand_fes.yaml) moved by the pad currents the arrays deliver, and
# its MCP/PIP angles read at the glove's rate, as a glove on that hand would read them (the
# model's own noise stands for the glove's and the tremor).
#
#   flexor, extensor (pad currents, mA) ─► hand (hand_model) ─► sampled (glove rate) ─► angles (°)
#
# The same ports as subsystems/glove_lsl.yaml, so a live graph runs on either
# (graphs/scan_trial_live.yaml: glove_input, rehabflow scan --live --glove simulated). The hand follows the
# currents the graph commands, not those the stimulator delivered after its envelope.
graph: glove_simulated
rate: 100             # Hz: the glove's rate
frame: 5

params:
  glove: {}           # (glove_lsl.yaml's: a simulated glove needs no stream nor calibration)
  hand_seed: 1        # the simulated subject's anatomy
  hand_grasp: {pads: [A1, A4, B2, B3, B4, C2], current: 10}                 # hand_model's presets:
  hand_release: {pads: [E3, E4, F2, F3, F4, G1, G2, G3, H2], current: 13}   # where the solutions lie

inputs: [flexor, extensor]
outputs: [angles]

blocks:
  hand:    {type: hand_model, seed: "${hand_seed}", grasp: "${hand_grasp}", release: "${hand_release}",
            flexor_rows: ABCD, extensor_rows: EFGH, doc: "the simulated hand, at the stimulation rate"}
  sampled: {type: rate_transition, rate: 100, doc: "read at the glove's rate (held between pulses)"}

wires:
  - flexor -> hand.flexor
  - extensor -> hand.extensor
  - hand.angles -> sampled -> angles
