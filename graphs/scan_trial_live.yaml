# One trial of the matrix scan, live (paper section 3.1, eq. 15; issue 14): one pad set of one
# array stimulated by a Rehastim2 at one amplitude for 1.5 s, the finger posture measured by a
# data glove as the mean of the last 0.5 s, scored by eq. 15, then 3.5 s without stimulation.
#
#   grasp_on ─► grasp_amplitude ─► grasp_array ──── pads ──┐
#   release_on ─► release_amplitude ─► release_array ─ pads ┼─► glove ─► measured (0.5 s) ─► score (eq. 15)
#   [grasp_amplitude, release_amplitude] ─► channels ─► stimulator (Rehastim2, the profile's channels)
#
#   rehabflow emulate rehastim2                                   # a Rehastim2 emulator: prints its port
#   rehabflow scan --subject graphs/subjects/subject1.yaml --posture grasp --live --set stimulator.port=PORT
#
# `rehabflow scan --live` (pipeline/scan/live.py) runs it once per trial and sets, per trial, what
# graphs/scan_trial.yaml's trials set: grasp_on.initial and release_on.initial (1 for the array
# scanned, 0 for the other), <posture>_amplitude.gain (mA), <posture>_array.sets (the pads),
# score.posture; the stimulator's envelope is the profile's stimulation.envelope with the scan's
# max_current. It reads score.rms, score.error and measured.out at the last sample of the
# stimulation. The glove (glove_input) is the profile's over LSL (subsystems/glove_lsl.yaml, what
# `rehabflow scan --live` uses unless --glove simulated) or the subject's simulated hand, moved by
# the pad currents (subsystems/glove_simulated.yaml, the default here, so that the file run on its
# own opens nothing: the stimulator applies its envelope and sends nothing unless --live); with
# the simulated hand, its fatigue and noise seed are carried from trial to trial as in simulation.
#
# The arrays compute which pads the channel's current reaches (for viewing, and for the simulated
# hand); no block here switches relays on the hardware side: the pads must be connected to the
# channel as the trial says (rehabflow scan --live asks the operator to, unless --arm).
graph: scan_trial_live
rate: 100             # Hz: the glove's rate (its LSL stream's nominal rate)
frame: 5              # 50 ms: one stimulator update per frame
duration: 5.0         # s: one trial, stimulation and rest
profile: subjects/subject1.yaml

params:
  glove_input: subsystems/glove_simulated.yaml   # or subsystems/glove_lsl.yaml (a data glove over LSL)

live:
  overrun: stop       # a frame later than its deadline ends the trial (and the stimulation)

blocks:
  grasp_on:          {type: step, rate: 20, time: 1.5, initial: 1.0, final: 0.0,
                      doc: "stimulate for 1.5 s, then rest (20 Hz: one sample per pulse)"}
  release_on:        {type: step, rate: 20, time: 1.5, initial: 0.0, final: 0.0}
  grasp_amplitude:   {type: gain, gain: 2.0, doc: "the grasp channel's current, mA (set per trial)"}
  release_amplitude: {type: gain, gain: 2.0}
  grasp_array:       {type: electrode_array, rows: ABCD, columns: 4, sets: [A1, A2],
                      doc: "the flexor (FPL) array: the trial's pads (set per trial)"}
  release_array:     {type: electrode_array, rows: EFGH, columns: 4, sets: [E1, E2],
                      doc: "the extensor (EDC) array"}
  channels:          {type: mux, inputs: 2, doc: "[FPL, EDC] currents, in the order of stimulation.channels"}
  stimulator:
    type: rehastim2
    port: ""          # --set stimulator.port=/dev/ttyUSB0 (or the emulator's); required live
    channels: ${stimulation.channels}
    labels: ${stimulation.labels}
    frequency: 20     # Hz (paper)
    pulse_width: 350  # µs, constant (paper)
    envelope: ${stimulation.envelope}
  glove:
    type: ${glove_input}
    glove: ${glove}
    hand_seed: ${hand_seed}
    hand_grasp: ${grasp}
    hand_release: ${release}
  measured: {type: moving_average, window: 50, doc: "the measured posture: the mean of the last 0.5 s"}
  score:    {type: posture_rms, posture: grasp}

wires:
  - grasp_on -> grasp_amplitude -> grasp_array.current
  - release_on -> release_amplitude -> release_array.current
  - grasp_amplitude -> channels.in1
  - release_amplitude -> channels.in2
  - channels -> stimulator.current
  - grasp_array.pads -> glove.flexor
  - release_array.pads -> glove.extensor
  - glove.angles -> measured -> score
