# One trial of the matrix scan, simulated (paper section 3.1, Figure 9, eq. 15): one pad set of
# one array stimulated at one amplitude for 1.5 s, the finger posture measured as the mean of its
# last 0.5 s (a glove's reading, averaged), scored by eq. 15, then 3.5 s of rest in which the
# hand returns and the muscles recover a little.
#
#   grasp_on, release_on ─► hand (arrays + hand_model) ─► glove (mean of 0.5 s) ─► score (eq. 15)
#
# `rehabflow scan` (pipeline/scan/simulated.py) runs it once per trial and sets, per trial:
#   grasp_on.initial, release_on.initial         1 for the array scanned, 0 for the other
#   hand.grasp_amplitude.gain (or release_…)     the trial's amplitude, mA
#   hand.grasp_array.sets (or release_…)         the trial's pads
#   score.posture                                grasp or release
#   hand.model.initial_fatigue, hand.model.noise_seed   the hand as the previous trial left it
# It reads score.rms, score.error and glove.out at the last sample of the stimulation, and
# hand.model.fatigue at the trial's last sample. The stimulation time is grasp_on's `time`, the
# measurement window glove's `window`, the trial the graph's duration.
graph: scan_trial
rate: 20              # Hz: the stimulation rate, one sample per pulse
frame: 20
duration: 5.0         # s: one trial, stimulation and rest
profile: subjects/subject1.yaml

blocks:
  grasp_on:   {type: step, time: 1.5, initial: 1.0, final: 0.0, doc: "stimulate for 1.5 s, then rest"}
  release_on: {type: step, time: 1.5, initial: 0.0, final: 0.0}
  hand:
    type: subsystems/hand_fes.yaml
    grasp_pads: [A1, A2]         # set by the scan for each trial
    grasp_current: 2.0
    release_pads: [E1, E2]
    release_current: 2.0
    hand_seed: ${hand_seed}
    hand_grasp: ${grasp}         # the simulated subject's anatomy is built around the paper's targets
    hand_release: ${release}
  glove: {type: moving_average, window: 10, doc: "the measured posture: the mean of the last 0.5 s"}
  score: {type: posture_rms, posture: grasp}

wires:
  - grasp_on -> hand.grasp
  - release_on -> hand.release
  - hand.angles -> glove -> score
