# The EMG intent chain of the paper (section 3.2 and Figure 10; eq. 16, 17, 26), as a subsystem.
# Surface EMG — by default a synthetic subject's, contaminated by the artifacts and M-waves of
# the stimulation it receives on `stim` — is cleaned by the comb filter, turned into the envelope
# and the intent coefficient α, thresholded into grasp/release and converted into per-channel
# currents.
#
#   stim ─► emg_in ─► comb ─► env ─► normalize ─┬─► threshold ─► intent, onsets
#                                                └─► law ───────► current, …
#
# `stim` is the stimulator command [FPL, EDC] in mA at the pulse rate (the law's `current`);
# the caller closes the loop through a delay (see graphs/emg_intent.yaml). `emg_input` chooses
# where the EMG comes from: emg_in_synthetic.yaml (the simulated subject), emg_in_daq.yaml (a DAQ
# card), emg_in_lsl.yaml (an amplifier over LSL); all in this folder.
graph: emg_intent_chain
rate: 2000
frame: 20

params:
  emg_input: emg_in_synthetic.yaml   # the EMG in: emg_in_synthetic.yaml, emg_in_daq.yaml or emg_in_lsl.yaml
  emg_rate: 2000          # Hz, EMG sampling rate (the rate the subject and the chain run at)
  stim_rate: 20           # Hz, stimulation frequency: the comb's N_s = emg_rate / stim_rate = 100
  seed: 1                 # the synthetic subject's noise
  activation: [{rest: 2}, {ramp: 1, to: 1}, {max: 2}, {ramp: 1, to: 0}, {rest: 2}]
  emg_amplitude: 0.5      # V RMS of the voluntary EMG in maximum contraction
  coupling: [1.0, 0.6]    # how much of each array's stimulation [FPL, EDC] reaches the electrode
  cutoff: 8.0             # Hz, envelope low-pass (lag ≈ 28 ms; lower is smoother but later)
  emg_rest: 0.0192        # V, EMG_0 (rehabflow calibrate writes it into the subject profile)
  emg_max: 0.398          # V, EMG_Max
  level: 0.3              # α threshold (paper: 0.3)
  hysteresis: 0.04        # around the level, for the intent state only (eq. 26 has none)
  emg_noise: ${emg_noise} # ν, α's noise in maximum contraction (sd of α at α = 1, in [0, 1/noise_band)):
                          # the subject profile's, from rehabflow calibrate --noise
  noise_band: 3.5         # z ≥ 0: the release edge sits z·ν·level below the level (in sd's of α's noise)
  dwell: 0.2              # s, minimum time in an intent state (the first one too) before the next transition
  k1: 14                  # mA, eq. 26 grasp gain (subject 1)
  k2: 43                  # mA, eq. 26 release gain (subject 1)
  min_current: 2.0        # mA, below it: no stimulation
  max_current: 15.0       # mA

inputs: [stim]
outputs: [alpha, intent, grasp_onset, release_onset, current, pulse_width, frequency, invalid,
          nan_count, emg, filtered, envelope]

blocks:
  emg_in:    {type: "${emg_input}", emg_rate: ${emg_rate}, stim_rate: ${stim_rate}, seed: ${seed},
              activation: ${activation}, emg_amplitude: ${emg_amplitude}, coupling: ${coupling}}
  comb:      {type: comb_filter, stim_rate: ${stim_rate}}
  env:       {type: emg_envelope, method: lowpass, cutoff: ${cutoff}, order: 2}
  normalize: {type: emg_normalize, rest: ${emg_rest}, max: ${emg_max}}
  threshold: {type: intent_threshold, level: ${level}, hysteresis: ${hysteresis}, dwell: ${dwell},
              noise: ${emg_noise}, noise_band: ${noise_band}}
  law:       {type: stim_intensity_law, rate: ${stim_rate}, frequency: ${stim_rate}, k1: ${k1}, k2: ${k2},
              level: ${level}, min_current: ${min_current}, max_current: ${max_current}}

wires:
  - stim -> emg_in.stim
  - emg_in.emg -> comb -> env.in
  - env.out -> normalize -> law.alpha
  - normalize -> threshold
  - normalize -> alpha
  - threshold.state -> intent
  - threshold.grasp_onset -> grasp_onset
  - threshold.release_onset -> release_onset
  - law.current -> current
  - law.pulse_width -> pulse_width
  - law.frequency -> frequency
  - law.invalid -> invalid
  - law.nan_count -> nan_count
  - emg_in.emg -> emg
  - comb -> filtered
  - env.out -> envelope
