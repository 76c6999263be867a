# Subject 3 of the paper (sections 5 and 6, eq. 26, Figure 14): the values graphs refer to as
# ${name}. Select it with 'profile:' in a graph or --profile graphs/subjects/subject3.yaml.

# Stimulation intensity law (eq. 26): PA_FPL = k1·(α − 0.3) for α > 0.3, PA_EDC = k2·α for α < 0.3
k1: 17                    # mA
k2: 47                    # mA

# Matrix-scan targets (section 6): the pads of each electrode array and the current found for
# them. The law peaks at about these currents: k1·(1 − 0.3) for grasp, k2·0.3 for release.
# (The simulated hand below is built around them; the scan's own choice is scan_* below.)
grasp:
  current: 12             # mA, flexor pollicis longus (FPL) array
  pads: [A4, B2, B3, B4, C1, C2, C3]
release:
  current: 14             # mA, extensor digitorum (EDC) array (the paper writes FDC)
  pads: [E2, E3, F1, F2, F3, F4, G2, G3, H2]

# The matrix scan (paper section 3.1, eq. 15):
#   rehabflow scan --subject graphs/subjects/subject3.yaml --posture grasp   (or release)
# stimulates candidate pad sets within this safety envelope until the finger posture is within
# the tolerance, and writes the pads and current it chose (scan_*) here, in place;
# graphs/reach_to_grasp.yaml stimulates them.
scan:
  max_current: 15         # mA: never above this (the subject's tolerance; at most 15)
  currents: [2, 15]       # mA: the amplitudes tried (paper: 2-15 mA) ...
  current_step: 1         # mA: ... in steps of the stimulator's resolution
  pads: [2, 12]           # how many pads a set may have (paper: n = 2-12)
  tolerance: 3            # °: stop when the posture error (eq. 15) is within it (paper: ±3°)
  exclude: []             # pads never to stimulate (skin lesions, pain)
scan_grasp_pads: [A4, B2, B3, B4, C1, C2, C3, C4]
scan_grasp_current: 13
scan_release_pads: [E4, F2, F3, G1, G3]
scan_release_current: 14

# The Rehastim2 of a live session (graphs/emg_intent_live.yaml): the channel of each array and
# the safety envelope its sink enforces whatever the law upstream asks (blocks/io/rehastim2).
stimulation:
  channels: [1, 2]        # Rehastim2 channels: 1 drives the FPL array (grasp), 2 the EDC array (release)
  labels: [FPL, EDC]
  envelope:
    max_current: 15       # mA: the subject's tolerance (the law's max_current, the scan's)
    max_pulse_width: 400  # µs: the law's 350 µs and a margin
    frequency: [18, 22]   # Hz: around the paper's 20 Hz
    max_charge: 6         # µC per phase: 15 mA × 400 µs
    max_step: 5           # mA per update: a faster rise is ramped (100 mA/s at 20 Hz)
    max_on: 20            # s of continuous stimulation on one array
    on_violation: clamp   # or refuse: 0 mA for an update outside the envelope

# The data glove of a live matrix scan (rehabflow scan --live; graphs/subsystems/glove_lsl.yaml):
# its LSL stream, the 8 channels over MCP and PIP of index, middle, ring and little finger (in
# that order; one-based indices or the stream's channel labels) and their calibration: each
# sensor's raw reading with the hand flat on a table (every joint 0°) and closed in a fist
# (flat_angles, fist_angles: [MCP, PIP] of every finger, or 8 values, measured with a goniometer).
# The readings here are examples for a 22-sensor CyberGlove (the paper's glove; 8-bit readings):
# read this subject's own in both postures before a live scan.
glove:
  name: CyberGlove        # the LSL stream's name ('' = any)
  stream_type: ""         # its type ('' = any)
  channels: 22            # channels in the stream
  sensors: [5, 6, 8, 9, 12, 13, 16, 17]    # index MPJ, PIJ, middle MPJ, PIJ, ring …, pinkie …
  session: rehabflow      # the LSL SessionID of the lab's streams
  flat: [218, 202, 223, 210, 214, 204, 219, 195]
  fist: [101, 75, 106, 83, 99, 80, 108, 73]
  flat_angles: [0, 0]     # ° [MCP, PIP]: flat on a table
  fist_angles: [90, 100]  # ° [MCP, PIP]: the fist, as the therapist closes it

# The simulated hand that stands in for this subject in simulation (hand_model): its anatomy is
# drawn from this seed around the paper's targets (grasp:, release: above), which makes them
# good solutions of the scan.
hand_seed: 3

# EMG intent calibration (eq. 17) and α's noise, written by
#   rehabflow calibrate graphs/emg_intent.yaml --subject graphs/subjects/subject3.yaml --noise
emg_rest: 0.0191795       # V, EMG_0: the envelope at rest
emg_max: 0.476492         # V, EMG_Max: the envelope in isometric maximum contraction
emg_noise: 0.115122       # ν, α's noise in maximum contraction (sd of α at α = 1): sizes the release band

# The synthetic subject that stands in for this subject in simulation (emg_synthetic)
emg_seed: 3
emg_amplitude: 0.6        # V RMS of the voluntary EMG in maximum contraction, after the sensor's gain
emg_coupling: [1.2, 0.7]  # share of each array's stimulation [FPL, EDC] that reaches the EMG electrode

# --- Reach-to-grasp training (graphs/reach_to_grasp.yaml; paper section 5, eq. 1-3, 12-14, 20-25) ---
# The simulated arm of this subject and the ILC designs that train it. M and G are the
# subject's (the paper gives none); B and K are eq. 2's; Table 1's PAMs pull through pulleys
# whose radius (not given) scales their hundreds of newtons to the joint model's torques.
reach_trial_length: 10.0          # s, one trial (paper: T = 10 s); --set reach_trial_length=…
reach_max_trials: 15              # stop here if the RMS error never gets below 2°
reach:
  shoulder:
    split: clamped                # antagonist_split mode (eq. 20): each actuator its own sign
    inertia: 0.03                 # kg·m², M (subject)
    damping: 0.01                 # N·m·s/rad, eq. 2
    stiffness: 0.005              # N·m/rad, eq. 2
    gravity_gain: 0.025            # N·m, G = g·sin θ (subject)
    model_stiffness: 0.03        # N·m/rad, K + g: what the ILCs assume (sin θ linearised)
    radius: 0.001                 # m, PAM pulley
    b_fes: 0.03                   # FES torque coefficient (eq. 22)
    pam_torque_gain: 1.366e-4     # N·m/kPa = radius × (F1 − K1·F0/K0) of Table 1's shoulder PAM
    pam_gain: 180.0               # kPa/rad, P-type ILC gain L of the PAM channel
    pam_shift: 1000               # samples at 1 kHz: the ILC's lead δ
    q_cutoff: 1.0                 # Hz, Q-filter
  elbow:
    split: signed                 # eq. 20 as printed: both actuators learn from every error
    inertia: 0.023                # kg·m², M (subject; eq. 21: 0.02)
    damping: 0.03                 # N·m·s/rad, eq. 21
    stiffness: 0.01               # N·m/rad, eq. 21
    gravity_gain: 0.02            # N·m, G = 0.02·θ (eq. 21)
    model_stiffness: 0.03         # N·m/rad, K + g: what the ILCs assume
    radius: 0.0002                # m, PAM pulley
    b_fes: 0.03                   # FES torque coefficient (eq. 22)
    pam_torque_gain: 7.893e-5     # N·m/kPa = radius × (F1 − K1·F0/K0) of Table 1's elbow PAM
    pam_gain: 320.0               # kPa/rad
    pam_shift: 1100               # samples
    q_cutoff: 1.0                 # Hz
  # the subject's effort during each trial's grasp phase (4 to 6.5 s), one line per trial: a
  # ramp to a peak activation that grows as the subject adapts (paper, Figure 17: no grasp in
  # the first trials, detected from the 4th, earlier later)
  activation:
    [{rest: 4.2}, {ramp: 1.0, to: 0.12}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7},
     {rest: 4.2}, {ramp: 1.0, to: 0.18}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7},
     {rest: 4.2}, {ramp: 1.0, to: 0.24}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7},
     {rest: 4.2}, {ramp: 1.0, to: 0.38}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7},
     {rest: 4.2}, {ramp: 1.0, to: 0.42}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7},
     {rest: 4.2}, {ramp: 1.0, to: 0.50}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7},
     {rest: 4.2}, {ramp: 1.0, to: 0.58}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7},
     {rest: 4.2}, {ramp: 1.0, to: 0.66}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7},
     {rest: 4.2}, {ramp: 1.0, to: 0.74}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7},
     {rest: 4.2}, {ramp: 1.0, to: 0.80}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7},
     {rest: 4.2}, {ramp: 1.0, to: 0.80}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7},
     {rest: 4.2}, {ramp: 1.0, to: 0.80}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7},
     {rest: 4.2}, {ramp: 1.0, to: 0.80}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7},
     {rest: 4.2}, {ramp: 1.0, to: 0.80}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7},
     {rest: 4.2}, {ramp: 1.0, to: 0.80}, {hold: 0.8}, {ramp: 0.3, to: 0}, {rest: 3.7}]
