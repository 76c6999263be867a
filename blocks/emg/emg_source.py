import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled, compiled_helper

from .emg_daq import daq_implementation
from .emg_files import FORMATS, at_rate, read_recording, segment

AFTER_END = ("stop", "zero", "hold", "repeat")
FILE_ONLY = ("channel", "stream", "start", "end")     # parameters of the file backend alone


@compiled_helper
def _play(k, samples, after, gain, y, stop):
    """Sample k of the recording; after its end: stop (0), zeros (1), hold (2), repeat (3)."""
    n = samples.shape[0]
    i = k
    if k >= n:
        if after == 1:
            for j in range(y.size):
                y[j] = 0.0
            return
        i = n - 1 if after != 3 else k % n
    for j in range(y.size):
        y[j] = gain * samples[i, j]
    if after == 0 and k >= n - 1:
        stop[0] = 1


ANALOGUE = In("in", rate="any", doc="analogue EMG (e.g. emg_synthetic.out)", unit="V")


class EmgSource(Block):
    """EMG sampling: delivers sampled EMG at the block's rate from a backend (paper section 3.2).

    backend synthetic:  y(k) = Q(clip(gain · u(t_k), −FS, FS))   the analogue EMG of a synthetic
                        subject (emg_synthetic) on the `in` port, sampled at the block's ticks
                        by an ADC of full scale ±FS and `bits` bits (Q rounds to the LSB 2·FS/2^bits;
                        bits 0: no quantisation)
    backend file:       y(k) = gain · s(k)   a recording, in volts (see below), read and checked
                        at load time: a missing, malformed or truncated file, NaN or infinite
                        samples, a channel or stream that is not in the file, a unit that is not
                        a voltage, or a rate other than the block's is refused (unless
                        resample: true, which resamples with scipy.signal.resample_poly).
                        start/end cut seconds start … end of it (end 0: to its end). After the
                        last sample: stop the run, zeros, hold the last sample, or repeat.
    Recordings: .npz with `signal` and `fs`; .npy or .csv, one column per channel, with `fs`
    given (all three in volts); EDF/BDF (edfio: each signal's physical dimension, V/mV/uV/nV);
    XDF from LabRecorder (pyxdf: a stream's channels at its nominal rate, each channel's <unit>,
    microvolts assumed where the file gives none); OpenSignals .h5 (h5py: ADC counts of PLUX EMG
    sensors, mV = raw · 3.0 / 2^bits − 1.5, bits from the device's `resolution`). The last three
    read their own rate and need the extra: pip install 'rehabflow[emg-files]'. `channel` picks
    channels by name or 1-based index (default: all); `stream` an XDF stream (name or type) or
    an OpenSignals device, when the file has several.
    backend daq:        y(k) = gain · v(k)   the analogue input `channel` of DAQ `device`, read at
                        the block's rate on the card's range that holds ±full_scale (an I/O
                        block: blocks/emg/emg_daq.py); daq_backend simulated (the device runs the
                        lab graph `lab`) or nidaqmx (an NI card, extra 'daq').
    The shipped graphs sample EMG at 2 kHz (their base rate). Relative file names are relative
    to the graph file's folder.
    """

    type = "emg_source"
    domain = "emg"
    acquisition = True      # the EMG as acquired: a replay plays the recorded samples instead
    params = (
        Param("backend", "choice", default="synthetic", choices=("synthetic", "file", "daq"),
              doc="where the EMG comes from"),
        Param("file", "string", default="", doc="file backend: the recording (" + ", ".join(FORMATS) + ")"),
        Param("fs", "float", default=0.0, unit="Hz", range="[0, inf)",
              doc="file backend: the recording's rate (required for .npy and .csv; an .npz carries its own)"),
        Param("channel", "data", default=None,
              doc="file backend: the channel(s) to play: a name, a 1-based index, or a list of "
                  "them (default: every channel of the file); daq backend: the analogue input(s), "
                  "e.g. ai0 (default ai0)"),
        Param("stream", "string", default="",
              doc="file backend: the XDF stream (its name or type) or OpenSignals device (its MAC "
                  "address), when the file holds several"),
        Param("start", "float", default=0.0, unit="s", range="[0, inf)",
              doc="file backend: play the recording from this time"),
        Param("end", "float", default=0.0, unit="s", range="[0, inf)",
              doc="file backend: play the recording up to this time (0: to its end)"),
        Param("resample", "bool", default=False,
              doc="file backend: resample a recording whose rate differs from the block's"),
        Param("after_end", "choice", default="stop", choices=AFTER_END,
              doc="file backend: after the last sample, stop the run, output zeros, hold, or repeat"),
        Param("gain", "float", default=1.0, doc="gain applied to the EMG (V/V)"),
        Param("full_scale", "float", default=10.0, unit="V", range="(0, inf)",
              doc="synthetic backend: ADC input range ±FS (NI PCI-6229: ±10 V)"),
        Param("bits", "int", default=16, range="[0, 32]", doc="synthetic backend: ADC resolution (0: none)"),
        Param("daq_backend", "choice", default="simulated", choices=("simulated", "nidaqmx"),
              doc="daq backend: the card, simulated or NI-DAQmx"),
        Param("device", "string", default="Dev1", doc="daq backend: the device (NI MAX name, or any)"),
        Param("lab", "string", default="", doc="daq backend, simulated: the lab graph the device runs"),
        Param("lab_params", "data", default={}, doc="daq backend, simulated: the lab graph's parameters"),
    )
    sample_time = "the base rate, or rate:; the synthetic backend samples its input at its ticks"

    @classmethod
    def implementation(cls, params):
        """backend: daq reads a DAQ channel at frame boundaries: an I/O block (emg_daq.py)."""
        return daq_implementation(cls) if params.backend == "daq" else cls

    @property
    def from_file(self) -> bool:
        return self.p.backend == "file"

    optional_ports = (ANALOGUE,)

    def ports(self):
        out = Out("out", doc="sampled EMG (one element per channel)", unit="V")
        return ([] if self.from_file else [ANALOGUE]), [out]

    def _recording(self):
        """The file's samples and rate, read once (validation and compilation share them)."""
        if getattr(self, "_read", None) is None:
            self._read = read_recording(str(self.path(self.p.file)), self.p.fs, channel=self.p.channel,
                                        stream=self.p.stream)
        return self._read

    def output_widths(self, in_widths):
        if self.from_file:
            return {"out": self._recording()[0].shape[1]}
        return {"out": in_widths["in"]}

    def check(self, ctx):
        if self.from_file:
            self._samples(ctx)        # refuses a rate other than the block's (or resamples)
        elif self.p.file:
            raise ParamError("file", "a file is given but the backend is synthetic",
                             "backend: file, or no file")
        else:
            for name in FILE_ONLY:
                if getattr(self.p, name) not in (None, "", 0.0):
                    raise ParamError(name, f"'{name}' picks from a recording, but the backend is synthetic",
                                     f"backend: file, or no {name}")

    def _samples(self, ctx):
        """The recording at the block's rate (resampled once if asked)."""
        cached = getattr(self, "_at_rate", None)
        if cached is None or cached[0] != ctx.fs:
            signal, file_fs = self._recording()
            signal = segment(signal, file_fs, self.p.start, self.p.end, self.p.file)
            cached = (ctx.fs, at_rate(signal, file_fs, ctx.fs, self.p.resample, self.p.file,
                                      "fs" if self.p.fs else "file"))
            self._at_rate = cached
        return cached[1]

    def data(self, ctx):
        bits, fs_clip = self.p.bits, self.p.full_scale
        common = {"from_file": self.from_file, "gain": self.p.gain, "fs_clip": fs_clip,
                  "lsb": 2.0 * fs_clip / 2.0 ** bits if bits else 0.0}
        if self.from_file:       # the analogue input exists only for the synthetic backend
            return {**common, "samples": self._samples(ctx), "after": AFTER_END.index(self.p.after_end)}
        return {**common, "samples": np.zeros((1, 1)), "after": 0}

    @compiled
    def step(k, from_file, gain, fs_clip, lsb, samples, after, u, y, stop):
        if from_file:
            _play(k, samples, after, gain, y, stop)
            return
        for j in range(y.size):
            x = gain * u[j]
            if lsb > 0.0:
                x = np.round(x / lsb) * lsb
                top = fs_clip - lsb             # a two's-complement ADC: −FS … FS − 1 LSB
            else:
                top = fs_clip
            if x > top:
                x = top
            elif x < -fs_clip:
                x = -fs_clip
            y[j] = x
