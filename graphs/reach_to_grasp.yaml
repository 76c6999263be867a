# Reach-to-grasp training in the hybrid system (paper section 5, Figures 11-13, eq. 1-3, 12-26):
# a simulated subject repeats 10 s reach-to-grasp trials; per joint (shoulder, elbow) the
# tracking error is split between the joint's PAM and its FES-driven antagonist (eq. 20), each
# learned from trial to trial by ILC (P-type for the PAM through its valve, Newton for the
# Hammerstein muscle at the 20 Hz pulse rate); the EMG intent chain decides the grasp in the
# grasp phase. Prints per trial the RMS and maximum error of both joints and whether and when
# the grasp was triggered; stops when both RMS errors are below 2° (or after max_trials).
#   rehabflow run graphs/reach_to_grasp.yaml                  # subject 1
#   rehabflow run graphs/reach_to_grasp.yaml --profile graphs/subjects/subject3.yaml
#
#   seq ─► err ─► split ─┬─► ilc_pam (1 kHz) ─► valve ─► pam_torque ─┐
#                        └─► ilc_fes (20 Hz) ─► muscle ─► hold ──────┴─► arm ─► err
#   emg chain (2 kHz) ─► intent ─► grasp (during the grasp phase) ─► console
#   intent ∧ grasp phase ─► hand.grasp,  reach phase ─► hand.release ─► arrays ─► hand model
#
# The joints follow eq. 1 (the PAM pulls towards +θ, FES towards −θ), so a positive error goes
# to the PAM (antagonist_split explains why eq. 20 as printed says FES). The subject's arm, the
# pulleys, the ILC designs and the effort in the grasp phase are the profile's `reach` section;
# --set reach_trial_length=… / reach_max_trials=… change the session.
#
# The hardware boundary (`hardware`, between the ILCs and the arm) is a subsystem chosen by
# reach_hardware: subsystems/arm_model.yaml (the default) is wires only, the pure simulation;
# subsystems/arm_daq.yaml puts the valves on a DAQ's analogue outputs and reads the joint angles
# from its encoders (and the PAM pressures), on a simulated device running the same arm as its
# lab, or on the lab's NI cards (daq_backend: nidaqmx; README "DAQ hardware"):
#   rehabflow run graphs/reach_to_grasp.yaml --set reach_hardware=subsystems/arm_daq.yaml
graph: reach_to_grasp
rate: 2000            # Hz: the EMG rate; the plant and its ILC run at 1 kHz, the FES at 20 Hz
frame: 100            # samples per frame (50 ms); results never depend on it
duration: 150.0       # s: room for max_trials = 15 trials; the run stops at convergence
profile: subjects/subject1.yaml

params:                         # defaults; a profile or --set overrides them
  reach_hardware: subsystems/arm_model.yaml   # or subsystems/arm_daq.yaml: the arm on a DAQ
  daq_backend: simulated        # arm_daq: simulated (the lab graph graphs/lab/reach_arm.yaml), or nidaqmx
  daq_analog_device: rig        # arm_daq: the analogue card (nidaqmx: e.g. Dev1, the PCI-6229)
  daq_counter_device: rig       # arm_daq: the encoders' card (nidaqmx: e.g. Dev2, the PCI-6602)
  daq_counter_clock: ""         # arm_daq, nidaqmx: the encoders' sample clock, e.g. /Dev1/ai/SampleClock
  daq_latency: 50               # arm_daq: output latency D, samples at 1 kHz (≥ the frame: 50 ms)
  daq_encoder_lines: 2500       # arm_daq: encoder lines per revolution

blocks:
  seq: {type: trial_sequencer, rate: 1000, trial_length: "${reach_trial_length}",
        doc: "Figure 13: prepare, reach out (hand opens), grasp at the goal, return; shoulder 60°, elbow 45°"}

  # ---------------------------------------------------------------- shoulder (PAM: flexion)
  sh_err:    {type: sum, signs: "+-", doc: "e = θ_d − θ"}
  sh_split:  {type: antagonist_split, positive_to: pam, mode: "${reach.shoulder.split}",
              doc: "eq. 20 with eq. 1's angle: a positive error calls for the PAM (see the block)"}
  sh_ilc_p:  {type: ilc_p, trial_length: "${reach_trial_length}", gain: "${reach.shoulder.pam_gain}",
              shift: "${reach.shoulder.pam_shift}", q_cutoff: "${reach.shoulder.q_cutoff}", lower: 0.0, upper: 600.0,
              model_inertia: "${reach.shoulder.inertia}", model_damping: "${reach.shoulder.damping}",
              model_stiffness: "${reach.shoulder.model_stiffness}", model_gain: "${reach.shoulder.pam_torque_gain}", model_lag: 0.04}
  sh_valve:  {type: pam, preset: shoulder_flexion, muscle: joint, valve_time_constant: 0.04,
              pressure_limits: [0, 600], external_reset: level, doc: "the proportional valve: command → pressure"}
  sh_pam:    {type: pam_torque, preset: shoulder_flexion, radius: "${reach.shoulder.radius}"}
  sh_fes_e:  {type: rate_transition, rate: 20, doc: "the FES channel's error at the pulse rate"}
  sh_ilc_f:  {type: ilc_newton, trial_length: "${reach_trial_length}", model_inertia: "${reach.shoulder.inertia}",
              model_damping: "${reach.shoulder.damping}", model_stiffness: "${reach.shoulder.model_stiffness}",
              model_gain: "${reach.shoulder.b_fes}"}
  sh_muscle: {type: fes_muscle, external_reset: level}
  sh_hold:   {type: rate_transition, rate: 1000}
  sh_arm:    {type: joint, inertia: "${reach.shoulder.inertia}", damping: "${reach.shoulder.damping}",
              stiffness: "${reach.shoulder.stiffness}", gravity: sin, gravity_gain: "${reach.shoulder.gravity_gain}",
              b_fes: "${reach.shoulder.b_fes}", external_reset: level}

  # ---------------------------------------------------------------- elbow (PAM: extension)
  el_err:    {type: sum, signs: "+-"}
  el_split:  {type: antagonist_split, positive_to: pam, mode: "${reach.elbow.split}"}
  el_ilc_p:  {type: ilc_p, trial_length: "${reach_trial_length}", gain: "${reach.elbow.pam_gain}",
              shift: "${reach.elbow.pam_shift}", q_cutoff: "${reach.elbow.q_cutoff}", lower: 0.0, upper: 600.0,
              model_inertia: "${reach.elbow.inertia}", model_damping: "${reach.elbow.damping}",
              model_stiffness: "${reach.elbow.model_stiffness}", model_gain: "${reach.elbow.pam_torque_gain}", model_lag: 0.04}
  el_valve:  {type: pam, preset: elbow_extension, muscle: joint, valve_time_constant: 0.04,
              pressure_limits: [0, 600], external_reset: level}
  el_pam:    {type: pam_torque, preset: elbow_extension, radius: "${reach.elbow.radius}"}
  el_fes_e:  {type: rate_transition, rate: 20}
  el_ilc_f:  {type: ilc_newton, trial_length: "${reach_trial_length}", model_inertia: "${reach.elbow.inertia}",
              model_damping: "${reach.elbow.damping}", model_stiffness: "${reach.elbow.model_stiffness}", model_gain: "${reach.elbow.b_fes}"}
  el_muscle: {type: fes_muscle, external_reset: level}
  el_hold:   {type: rate_transition, rate: 1000}
  el_arm:    {type: joint, inertia: "${reach.elbow.inertia}", damping: "${reach.elbow.damping}",
              stiffness: "${reach.elbow.stiffness}", gravity: linear, gravity_gain: "${reach.elbow.gravity_gain}",
              b_fes: "${reach.elbow.b_fes}", external_reset: level}

  # ---------------------------------------------------------------- the hardware boundary
  hardware:  {type: "${reach_hardware}", doc: "the plant model's own wires, or the arm on a DAQ"}

  # ---------------------------------------------------------------- hand: EMG intent (section 3)
  emg:
    type: subsystems/emg_intent_chain.yaml
    seed: ${emg_seed}
    emg_amplitude: ${emg_amplitude}
    coupling: ${emg_coupling}
    emg_rest: ${emg_rest}
    emg_max: ${emg_max}
    k1: ${k1}
    k2: ${k2}
    activation: ${reach.activation}
  stimulator: {type: unit_delay, initial: [0.0, 0.0],
               doc: "the hand arrays' command reaches the electrodes at the next pulse (50 ms)"}
  intent:    {type: rate_transition, rate: 1000, doc: "α > 0.3: grasp (the chain's intent, at 1 kHz)"}
  grasp:     {type: trial_event, trial_length: "${reach_trial_length}",
              doc: "whether and when the intent fired during the grasp phase"}

  # ---------------------------------------------------------------- hand: FES arrays (section 3.1)
  # the pads and currents the matrix scan wrote into the profile (rehabflow scan), on the
  # subject's simulated hand: the grasp array while the intent fires in the grasp phase, the
  # release array while reaching out (Figure 13 b)
  hand:
    type: subsystems/hand_fes.yaml
    grasp_pads: ${scan_grasp_pads}
    grasp_current: ${scan_grasp_current}
    release_pads: ${scan_release_pads}
    release_current: ${scan_release_current}
    hand_seed: ${hand_seed}
    hand_grasp: ${grasp}
    hand_release: ${release}
  intent_on:  {type: compare_to_constant, operator: ">", constant: 0.5, doc: "the intent as a bool"}
  grasp_stim: {type: logical_operator, operator: AND, doc: "the intent fired, in the grasp phase"}
  closed_at:  {type: sample_hold, edge: falling, doc: "eq. 15 to the grasp posture when the grasp stimulation ends"}
  opened_at:  {type: sample_hold, edge: falling, doc: "eq. 15 to the release posture at the end of the reach"}

  # ---------------------------------------------------------------- per-trial report, stop
  metrics:   {type: trial_metrics, trial_length: "${reach_trial_length}", inputs: 2, threshold: 2.0,
              max_trials: "${reach_max_trials}"}
  say_grasp: {type: console, inputs: 4,
              format: "trial {0}: shoulder RMS {1[0]:5.2f}° max {2[0]:5.2f}° | elbow RMS {1[1]:5.2f}° max {2[1]:5.2f}° | grasp triggered at {3:.2f} s"}
  say_none:  {type: console, inputs: 3,
              format: "trial {0}: shoulder RMS {1[0]:5.2f}° max {2[0]:5.2f}° | elbow RMS {1[1]:5.2f}° max {2[1]:5.2f}° | grasp not triggered"}
  say_hand:  {type: console, inputs: 3,
              format: "  hand, trial {0}: opened to {1:.1f}° of the release posture, closed to {2:.1f}° of the grasp posture (eq. 15)"}
  say_open:  {type: console, inputs: 2,
              format: "  hand, trial {0}: opened to {1:.1f}° of the release posture, not closed (no grasp intent)"}
  say_done:  {type: console, inputs: 1, format: "converged: both RMS errors below 2° after {0} trials"}
  say_out:   {type: console, inputs: 1, format: "stopped after {0} trials: the RMS error is not below 2° yet"}
  end:       {type: stop_simulation}

wires:
  # shoulder
  - seq.shoulder -> sh_err.in1
  - hardware.sh_angle -> sh_err.in2
  - sh_err -> sh_split
  - sh_split.pam -> sh_ilc_p -> hardware.sh_command
  - hardware.sh_valve -> sh_valve.command
  - sh_arm.angle -> hardware.sh_model_angle
  - sh_valve.pressure -> sh_pam.pressure
  - sh_arm.angle -> sh_pam.angle
  - sh_arm.velocity -> sh_pam.velocity
  - sh_pam.torque -> sh_arm.tau_p
  - sh_split.fes -> sh_fes_e -> sh_ilc_f -> sh_muscle.in
  - sh_muscle.out -> sh_hold -> sh_arm.tau_fes
  - sh_hold -> hardware.sh_fes
  - seq.reset -> sh_valve.reset
  - seq.reset -> sh_muscle.reset
  - seq.reset -> sh_arm.reset
  # elbow
  - seq.elbow -> el_err.in1
  - hardware.el_angle -> el_err.in2
  - el_err -> el_split
  - el_split.pam -> el_ilc_p -> hardware.el_command
  - hardware.el_valve -> el_valve.command
  - el_arm.angle -> hardware.el_model_angle
  - el_valve.pressure -> el_pam.pressure
  - el_arm.angle -> el_pam.angle
  - el_arm.velocity -> el_pam.velocity
  - el_pam.torque -> el_arm.tau_p
  - el_split.fes -> el_fes_e -> el_ilc_f -> el_muscle.in
  - el_muscle.out -> el_hold -> el_arm.tau_fes
  - el_hold -> hardware.el_fes
  - seq.reset -> el_valve.reset
  - seq.reset -> el_muscle.reset
  - seq.reset -> el_arm.reset
  # hand
  - emg.current -> stimulator -> emg.stim
  - emg.intent -> intent -> grasp.in
  - seq.grasp -> grasp.enable
  - seq.grasp -> grasp_stim.in1
  - intent -> intent_on -> grasp_stim.in2
  - grasp_stim -> hand.grasp
  - seq.hand_open -> hand.release
  - hand.grasp_error -> closed_at.in
  - grasp_stim -> closed_at.trigger
  - hand.release_error -> opened_at.in
  - seq.hand_open -> opened_at.trigger
  # report
  - sh_err -> metrics.in1
  - el_err -> metrics.in2
  - grasp.fired_done -> say_grasp.trigger
  - metrics.trial -> say_grasp.in1
  - metrics.rms -> say_grasp.in2
  - metrics.max -> say_grasp.in3
  - grasp.time -> say_grasp.in4
  - grasp.missed_done -> say_none.trigger
  - metrics.trial -> say_none.in1
  - metrics.rms -> say_none.in2
  - metrics.max -> say_none.in3
  - metrics.converged -> say_done.trigger
  - metrics.trial -> say_done.in1
  - metrics.exhausted -> say_out.trigger
  - metrics.trial -> say_out.in1
  - grasp.fired_done -> say_hand.trigger
  - metrics.trial -> say_hand.in1
  - opened_at -> say_hand.in2
  - closed_at -> say_hand.in3
  - grasp.missed_done -> say_open.trigger
  - metrics.trial -> say_open.in1
  - opened_at -> say_open.in2
  - metrics.end -> end
