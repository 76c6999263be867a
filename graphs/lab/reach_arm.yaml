# The lab a simulated DAQ device runs for graphs/subsystems/arm_daq.yaml: the subject's arm in
# the exoskeleton, as graphs/reach_to_grasp.yaml models it (the same valves, PAMs and joints,
# with the profile's `reach` values), wired to the device's channels through the scalings of
# the lab's valves and sensors. Its ports are the device's channels:
#   ao0, ao1  valve commands, 0-10 V = 0-600 kPa (shoulder, elbow)
#   ao2, ao3  the FES muscles' torques (a stand-in for the stimulated muscles), 1 V = 0.1
#   ai0, ai1  pressure sensors, 0-600 kPa = 0-10 V
#   ctr0, ctr1  the joints' encoders: position in lines (encoder_lines per turn)
# Each trial starts with the arm back at rest (the joints' and valves' reset), as the plant
# model does: the lab keeps the trials' time itself, on the device's sample clock.
graph: reach_arm_lab
rate: 1000

params:
  trial_length: 10.0        # s (the session's reach_trial_length)
  shoulder: {}              # the profile's reach.shoulder (inertia, damping, …)
  elbow: {}                 # the profile's reach.elbow
  encoder_lines: 2500       # lines (pulses) per revolution of both encoders
  kpa_per_volt: 60.0        # the valves' input and the pressure sensors' scale
  fes_per_volt: 0.1         # the FES stand-in: torque per volt

inputs: [ao0, ao1, ao2, ao3]
outputs: [ai0, ai1, ctr0, ctr1]

blocks:
  trials:    {type: trial_sequencer, rate: 1000, trial_length: "${trial_length}",
              phase_times: [0, 0.001, 0.002, 0.003],
              doc: "the arm back at rest at each trial's start (only its reset is used: any phases do)"}
  sh_input:  {type: gain, gain: "${kpa_per_volt}", doc: "valve command V → kPa"}
  sh_valve:  {type: pam, preset: shoulder_flexion, muscle: joint, valve_time_constant: 0.04,
              pressure_limits: [0, 600], external_reset: level}
  sh_pam:    {type: pam_torque, preset: shoulder_flexion, radius: "${shoulder.radius}"}
  sh_fes:    {type: gain, gain: "${fes_per_volt}"}
  sh_arm:    {type: joint, inertia: "${shoulder.inertia}", damping: "${shoulder.damping}",
              stiffness: "${shoulder.stiffness}", gravity: sin, gravity_gain: "${shoulder.gravity_gain}",
              b_fes: "${shoulder.b_fes}", external_reset: level}
  sh_sensor: {type: gain, gain: 0.016666666666666666, doc: "pressure sensor kPa → V (1/60)"}
  sh_turns:  {type: gain, gain: 0.15915494309189535, doc: "rad → turns (1/2π)"}
  sh_lines:  {type: gain, gain: "${encoder_lines}", doc: "turns → encoder lines"}

  el_input:  {type: gain, gain: "${kpa_per_volt}"}
  el_valve:  {type: pam, preset: elbow_extension, muscle: joint, valve_time_constant: 0.04,
              pressure_limits: [0, 600], external_reset: level}
  el_pam:    {type: pam_torque, preset: elbow_extension, radius: "${elbow.radius}"}
  el_fes:    {type: gain, gain: "${fes_per_volt}"}
  el_arm:    {type: joint, inertia: "${elbow.inertia}", damping: "${elbow.damping}",
              stiffness: "${elbow.stiffness}", gravity: linear, gravity_gain: "${elbow.gravity_gain}",
              b_fes: "${elbow.b_fes}", external_reset: level}
  el_sensor: {type: gain, gain: 0.016666666666666666}
  el_turns:  {type: gain, gain: 0.15915494309189535}
  el_lines:  {type: gain, gain: "${encoder_lines}"}

wires:
  - ao0 -> sh_input -> sh_valve.command
  - sh_valve.pressure -> sh_pam.pressure
  - sh_arm.angle -> sh_pam.angle
  - sh_arm.velocity -> sh_pam.velocity
  - sh_pam.torque -> sh_arm.tau_p
  - ao2 -> sh_fes -> sh_arm.tau_fes
  - sh_valve.pressure -> sh_sensor -> ai0
  - sh_arm.angle -> sh_turns -> sh_lines -> ctr0
  - trials.reset -> sh_valve.reset
  - trials.reset -> sh_arm.reset

  - ao1 -> el_input -> el_valve.command
  - el_valve.pressure -> el_pam.pressure
  - el_arm.angle -> el_pam.angle
  - el_arm.velocity -> el_pam.velocity
  - el_pam.torque -> el_arm.tau_p
  - ao3 -> el_fes -> el_arm.tau_fes
  - el_valve.pressure -> el_sensor -> ai1
  - el_arm.angle -> el_turns -> el_lines -> ctr1
  - trials.reset -> el_valve.reset
  - trials.reset -> el_arm.reset
