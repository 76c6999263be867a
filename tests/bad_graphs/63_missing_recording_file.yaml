# expect: parameter 'file' of emg_source:
# expect: no such file
# at: 12:51
# block: emg
# allowed: an existing recording file
graph: missing_file
rate: 2000
frame: 20
blocks:
  # the file backend reads the recording to learn its width: one missing file, one message
  # (not one per pass of width propagation, nor again from the block's own check)
  emg:    {type: emg_source, backend: file, file: no_such_recording.npz}
  rect:   {type: abs}
  env:    {type: butter_lowpass, cutoff: 4.0, order: 2}
wires:
  - emg -> rect -> env
