# The paper's EMG-triggered grasp and release, live (section 3.2 and section 5; eq. 16, 17, 26):
# EMG in, comb filter, envelope, α, threshold and intensity law, and the currents out to a
# Rehastim2 on the channels and within the safety envelope of the subject's profile
# (`stimulation:`); the arrays show which pads the currents reach.
#
#   rehabflow emulate rehastim2                       # a Rehastim2 emulator: prints its port
#   rehabflow run graphs/emg_intent_live.yaml --live --set stimulator.port=PORT
#   rehabflow run graphs/emg_intent_live.yaml --live --shadow --set stimulator.port=/dev/ttyUSB0
#
# The EMG comes from the simulated subject by default (it feels the stimulation it is sent, one
# pulse later); --set emg_input=emg_in_daq.yaml reads it from a DAQ card, emg_in_lsl.yaml from
# an amplifier over LSL (graphs/subsystems/). Without --live nothing is opened: the envelope is
# applied and its hits recorded, as a rehearsal of the session.
graph: emg_intent_live
rate: 2000            # Hz, the EMG rate
frame: 20             # samples per frame (10 ms): at most one stimulator update (50 ms) per frame
duration: 20.0        # s (--duration for a longer session)
profile: subjects/subject1.yaml

params:
  emg_input: emg_in_synthetic.yaml   # emg_in_synthetic.yaml, emg_in_daq.yaml or emg_in_lsl.yaml

live:
  overrun: warn       # a late frame is counted and reported; the stimulator stops on its own when
                      # frames stop coming (its stale_after, 100 ms); `stop` ends the session at once

blocks:
  chain:
    type: subsystems/emg_intent_chain.yaml
    emg_input: ${emg_input}
    seed: ${emg_seed}
    emg_amplitude: ${emg_amplitude}
    coupling: ${emg_coupling}
    emg_rest: ${emg_rest}
    emg_max: ${emg_max}
    k1: ${k1}
    k2: ${k2}
    max_current: ${stimulation.envelope.max_current}
    # the simulated subject's intent (graphs/emg_intent.yaml's): three grasps and a weak effort
    # that opens the hand (eq. 26: α < 0.3)
    activation: [{rest: 2}, {ramp: 0.2, to: 0.8}, {hold: 2.5}, {ramp: 0.2, to: 0}, {rest: 1.5},
                 {ramp: 0.2, to: 1}, {max: 2}, {ramp: 0.2, to: 0}, {rest: 1.5},
                 {ramp: 0.2, to: 0.15}, {hold: 2}, {ramp: 0.2, to: 0}, {rest: 1},
                 {ramp: 0.2, to: 0.6}, {hold: 2}, {ramp: 0.2, to: 0}, {rest: 3.9}]
  stimulator:
    type: rehastim2
    port: ""          # --set stimulator.port=/dev/ttyUSB0 (or the emulator's); required live
    channels: ${stimulation.channels}
    labels: ${stimulation.labels}
    frequency: 20     # Hz: the law's, the comb filter's N_s = 2000 / 20
    pulse_width: input
    envelope: ${stimulation.envelope}
  felt: {type: unit_delay, initial: [0.0, 0.0],
         doc: "the simulated subject feels a command at the next pulse (one period at 20 Hz)"}
  arrays: {type: demux, outputs: 2}
  grasp_array:   {type: electrode_array, rows: ABCD, columns: 4, sets: "${scan_grasp_pads}",
                  doc: "the flexor (FPL) array on channel 1: the pads the matrix scan chose"}
  release_array: {type: electrode_array, rows: EFGH, columns: 4, sets: "${scan_release_pads}",
                  doc: "the extensor (EDC) array on channel 2"}

wires:
  - chain.current -> stimulator.current
  - chain.pulse_width -> stimulator.pulse_width
  - chain.current -> felt -> chain.stim
  - chain.current -> arrays
  - arrays.out1 -> grasp_array.current
  - arrays.out2 -> release_array.current
