# Finger angles from a data glove over Lab Streaming Layer (issue 14 part 5): the glove's stream
# (lsl_in), its 8 flexion sensors over MCP and PIP of index, middle, ring and little finger picked
# in posture_rms's order, and their calibration from two postures, the hand flat and a fist
# (glove_calibration). Stream and calibration are the subject profile's `glove:` section.
#
#   glove's LSL stream ─► sensors (lsl_in: glove.sensors) ─► calibration ─► angles (°)
#
# The same ports as subsystems/glove_simulated.yaml: `flexor` and `extensor` (the pad currents)
# are not used here, the subject's own hand receives the stimulation. A glove that sends nothing
# for 0.25 s is lost and stops the run (and with it the stimulation): a posture measured from
# held samples would not be the posture the trial gave.
graph: glove_lsl
rate: 100             # Hz: the glove stream's nominal rate
frame: 5

params:
  glove: {}           # the profile's glove: section (name, stream_type, channels, sensors, session, flat, fist, …)
  hand_seed: 1        # (glove_simulated.yaml's: not used by a real glove)
  hand_grasp: {}
  hand_release: {}

inputs: [flexor, extensor]
outputs: [angles]

blocks:
  sensors:     {type: lsl_in, name: "${glove.name}", stream_type: "${glove.stream_type}",
                channels: "${glove.channels}", select: "${glove.sensors}", session_id: "${glove.session}",
                late: hold, deadline: 0.002, lost_after: 0.25, on_lost: stop,
                doc: "the glove's raw readings of the 8 flexion sensors"}
  calibration: {type: glove_calibration, flat: "${glove.flat}", fist: "${glove.fist}",
                flat_angles: "${glove.flat_angles}", fist_angles: "${glove.fist_angles}"}

wires:
  - sensors -> calibration -> angles
