# The hardware boundary of graphs/reach_to_grasp.yaml on a DAQ: the valve commands leave on
# analogue outputs, the joint angles come back from encoders on counters and the PAM pressures
# from pressure sensors on analogue inputs (the paper's lab: a PCI-6229 for analogue I/O, a
# PCI-6602 for the encoders). Select it with --set reach_hardware=subsystems/arm_daq.yaml (or
# reach_hardware: in the profile); the daq_… values (graphs/reach_to_grasp.yaml's params, a
# profile or --set) choose the backend, devices and settings.
#
#   sh_command, el_command (kPa) ─┐
#   sh_fes, el_fes (FES torque) ──┴─► mux ─► valves (analog_out ao0…ao3, V) ─► the arm
#   the arm ─► encoders (counter_in ctr0, ctr1) ─► demux ─► sh_angle, el_angle (rad)
#   the arm ─► pressures (analog_in ai0, ai1, kPa)
#
# On the simulated backend the device runs graphs/lab/reach_arm.yaml: the same valves, PAMs and
# joints as the plant model, with the sensors' and valves' scalings. The FES torques go out on
# ao2 and ao3 only as a stand-in: in the lab the muscles are the subject's, stimulated by the
# stimulator (not a DAQ channel), so on nidaqmx those two outputs drive nothing. The plant
# model's blocks of the including graph keep running beside the hardware, fed the same
# commands (sh_valve, el_valve): their angles are the model's prediction, sh_angle and
# el_angle what the encoders measure.
graph: arm_daq
rate: 2000            # Hz (the including graph's: a subsystem runs at its rates)

params:
  # what the simulated device's lab needs of the session (the same for the three blocks)
  lab_params: {trial_length: "${reach_trial_length}", shoulder: "${reach.shoulder}",
               elbow: "${reach.elbow}", encoder_lines: "${daq_encoder_lines}"}

inputs: [sh_command, el_command, sh_fes, el_fes, sh_model_angle, el_model_angle]
outputs: [sh_valve, el_valve, sh_angle, el_angle]

blocks:
  commands:  {type: mux, inputs: 4}
  valves:    {type: analog_out, backend: "${daq_backend}", device: "${daq_analog_device}",
              channels: [ao0, ao1, ao2, ao3], latency: "${daq_latency}", unit: "kPa (ao0, ao1), FES torque",
              scale: [0.016666666666666666, 0.016666666666666666, 10.0, 10.0], output_range: [0, 10],
              safe: 0.0, lab: ../lab/reach_arm.yaml, lab_params: "${lab_params}",
              doc: "the proportional valves (0-10 V = 0-600 kPa; 0 V vents) and the FES stand-in"}
  encoders:  {type: counter_in, rate: 1000, backend: "${daq_backend}", device: "${daq_counter_device}",
              channels: [ctr0, ctr1], pulses_per_rev: "${daq_encoder_lines}", decoding: x4,
              clock: "${daq_counter_clock}", lab: ../lab/reach_arm.yaml, lab_params: "${lab_params}",
              doc: "the shoulder and elbow encoders: zero at the start position"}
  angles:    {type: demux, outputs: 2}
  pressures: {type: analog_in, rate: 1000, backend: "${daq_backend}", device: "${daq_analog_device}",
              channels: [ai0, ai1], input_range: [0, 10], scale: 60.0, unit: kPa,
              lab: ../lab/reach_arm.yaml, lab_params: "${lab_params}",
              doc: "the PAM pressure sensors (0-10 V = 0-600 kPa), recorded for the session"}

wires:
  - sh_command -> commands.in1
  - el_command -> commands.in2
  - sh_fes -> commands.in3
  - el_fes -> commands.in4
  - commands -> valves
  - encoders -> angles
  - angles.out1 -> sh_angle
  - angles.out2 -> el_angle
  - sh_command -> sh_valve
  - el_command -> el_valve
