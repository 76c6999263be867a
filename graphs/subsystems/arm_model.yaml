# The hardware boundary of graphs/reach_to_grasp.yaml when the arm is the plant model (the
# default): no hardware, so the boundary is wires only. The valve commands go straight to the
# model's valves and the model's joint angles straight back to the tracking errors: the graph
# is exactly the pure simulation. The other choice is subsystems/arm_daq.yaml (the same ports).
graph: arm_model
rate: 2000            # Hz (the including graph's: a subsystem runs at its rates)

inputs: [sh_command, el_command, sh_fes, el_fes, sh_model_angle, el_model_angle]
outputs: [sh_valve, el_valve, sh_angle, el_angle]

blocks: {}            # none: wires only

wires:
  - sh_command -> sh_valve
  - el_command -> el_valve
  - sh_model_angle -> sh_angle
  - el_model_angle -> el_angle
