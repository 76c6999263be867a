import math
from fractions import Fraction

import numpy as np
from numba import uint64

from pipeline.block import Block, In, Out, Param, ParamError, compiled, compiled_helper

from blocks.signal.rng import next_u64, seed_state
from blocks.signal.sos_filter import sos_cascade


DEFAULT_SCRIPT = [{"rest": 2.0}, {"ramp": 1.0, "to": 1.0}, {"max": 2.0}, {"ramp": 1.0, "to": 0.0},
                  {"rest": 2.0}, {"ramp": 2.0, "to": 0.6}, {"hold": 2.0}, {"ramp": 1.0, "to": 0.0},
                  {"rest": 1.0}]
SEGMENT_KINDS = ("rest", "max", "hold", "ramp")
SEGMENT_HELP = ("a list of segments: {rest: S} (α 0), {max: S} (maximum contraction, 1), "
                "{hold: S} or {hold: S, level: L}, {ramp: S, to: L}; S in seconds, L in [0, 1]; "
                "or the text 'input' (activation from the drive input)")
TWO_PI = 2.0 * math.pi
# the model's constants, in one array `c`
GAIN, SPIKE, TAIL0, DECAY, MWAVE, I_TH, I_SAT, SIGMA = range(8)
MAINS_PERIOD_MAX = 1_000_000          # samples: a mains frequency must repeat within this
# Irwin–Hall noise: four 16-bit uniforms summed, centred and scaled to unit variance
_FIELD = uint64(0xFFFF)
_IH_MEAN = 4 * 65535 / 2
_IH_SCALE = 1.0 / math.sqrt(4 * (65536 ** 2 - 1) / 12)


def activation_script(segments, fs: float) -> np.ndarray:
    """The scripted activation, one value per sample: rests, holds, linear ramps, maxima.

    Each segment starts from the level the previous one ended at (0 at the start). A ramp of
    n samples from a to b takes a + (b − a)·i/n for i = 0 … n−1, so it reaches b on the first
    sample after it. One more entry, the level the script ends at, is appended.
    """
    if not isinstance(segments, (list, tuple)) or not segments:
        raise ParamError("activation", f"expected {SEGMENT_HELP}, got {segments!r}", SEGMENT_HELP)
    level, parts = 0.0, []
    for i, seg in enumerate(segments):
        where = f"segment {i + 1}"
        kinds = [key for key in SEGMENT_KINDS if isinstance(seg, dict) and key in seg]
        extra = set(seg) - set(SEGMENT_KINDS) - {"to", "level"} if isinstance(seg, dict) else set()
        if len(kinds) != 1 or extra:
            raise ParamError("activation", f"{where} ({seg!r}) is not one of rest/max/hold/ramp",
                             SEGMENT_HELP)
        kind = kinds[0]
        seconds = seg[kind]
        if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not seconds > 0:
            raise ParamError("activation", f"{where}: {kind} needs a duration in seconds > 0, got {seconds!r}",
                             SEGMENT_HELP)
        n = int(round(seconds * fs))
        if n < 1:
            raise ParamError("activation", f"{where}: {seconds:g} s is less than one sample", SEGMENT_HELP)
        target = seg.get("to", seg.get("level"))
        if kind == "ramp" and target is None:
            raise ParamError("activation", f"{where}: a ramp needs 'to: LEVEL'", SEGMENT_HELP)
        if kind != "ramp" and "to" in seg or kind in ("rest", "max") and "level" in seg:
            raise ParamError("activation", f"{where}: {kind} takes no level", SEGMENT_HELP)
        if target is not None and (isinstance(target, bool) or not isinstance(target, (int, float))
                                   or not 0.0 <= target <= 1.0):
            raise ParamError("activation", f"{where}: level {target!r} is not in [0, 1]", SEGMENT_HELP)
        if kind == "ramp":
            parts.append(level + (float(target) - level) * np.arange(n) / n)
            level = float(target)
            continue
        level = {"rest": 0.0, "max": 1.0}.get(kind, level if target is None else float(target))
        parts.append(np.full(n, level))
    return np.concatenate(parts + [np.array([level])])


def _band_design(low, high, order, fs):
    from scipy.signal import butter, sosfilt  # lazily: scipy.signal takes ~1 s to import
    sos = butter(order, [low, high], btype="bandpass", fs=fs, output="sos")
    impulse = np.zeros(int(4 * fs))
    impulse[0] = 1.0
    rms = math.sqrt(float(np.sum(sosfilt(sos, impulse) ** 2)))  # output RMS for unit white noise
    return sos, rms


def mwave_template(latency: float, duration: float, fs: float) -> np.ndarray:
    """The evoked response after one pulse, peak 1: zero for `latency`, then one biphasic
    cycle sin(2π t / duration) for `duration` seconds."""
    t = np.arange(int(math.ceil((latency + duration) * fs)) + 1) / fs - latency
    shape = np.where((t >= 0) & (t < duration), np.sin(TWO_PI * t / duration), 0.0)
    peak = np.max(np.abs(shape))
    return shape / peak if peak > 0 else shape


@compiled_helper
def _noise(rng):
    """Unit-variance white noise from one 64-bit draw: the sum of its four 16-bit fields
    (Irwin–Hall, n = 4: approximately Gaussian, kurtosis 2.7, |z| ≤ 3.46), a quarter of the
    cost of Box–Muller's logarithm, square root and sine."""
    v = next_u64(rng)
    total = (v & _FIELD) + ((v >> uint64(16)) & _FIELD) + ((v >> uint64(32)) & _FIELD) + (v >> uint64(48))
    return (float(total) - _IH_MEAN) * _IH_SCALE


def mains_table(frequency: float, fs: float) -> np.ndarray | None:
    """One period of sin(2π·f·k/fs): f/fs = p/q exactly gives a period of q samples (None if
    q is too long)."""
    ratio = Fraction(frequency).limit_denominator(10 ** 9) / Fraction(fs).limit_denominator(10 ** 9)
    q = ratio.denominator
    if q > MAINS_PERIOD_MAX or not math.isclose(float(ratio), frequency / fs, rel_tol=1e-12):
        return None
    i = np.arange(q)
    return np.sin(TWO_PI * ((i * ratio.numerator) % q) / q)


@compiled_helper
def _activation(k, script, scripted, repeat, drive):
    """a(k): sample k of the script (its last entry is the level it ends at: held after the
    end, unless repeated), or the drive input clipped to [0, 1]."""
    if not scripted:
        a = drive[0]
        return min(max(a, 0.0), 1.0) if a == a else 0.0
    n = script.size - 1
    if k < n:
        return script[k]
    return script[k % n] if repeat else script[n]


DRIVE = In("drive", width=1, doc="activation a(k) in [0, 1] (clipped)")


class EmgSynthetic(Block):
    """A synthetic subject's surface EMG under FES: voluntary EMG, stimulation artifacts, M-waves.

    x(k) = g·a(k)·b(k)                           voluntary EMG: b = white noise band-passed
                                                 to [low, high] (≈20–450 Hz), unit RMS
         + Σ_pulses I·(A_s·δ(k − k_p) + A_t·e^(−(k − k_p)/(τ·fs)))    artifact: spike + tail
         + M·r(I)·m(k − k_p)                     M-wave: template m (latency, one biphasic cycle),
                                                 recruitment r(I) = clip((I − I_th)/(I_sat − I_th), 0, 1)
         + A_mains·sin(2π·f_mains·k/fs) + σ·n(k)                        mains and sensor noise
    a(k) is the activation: a scripted profile (rest, ramps, maximum contractions) or the drive
    input. Pulses come every N_s = fs / stim_rate samples (k_p = offset + m·N_s) at the current
    the stim input commands then (per stimulation channel, weighted by `coupling`; no pulse at
    0 mA), so the artifacts follow what the graph commands. Ground truth for scoring: the
    activation a(k) and the artifact-free voluntary EMG g·a(k)·b(k). Deterministic from `seed`
    (xoshiro256**, blocks.signal.rng): each sample draws two 64-bit numbers, b's white input and
    the sensor noise n, each the sum of its four 16-bit parts (Irwin–Hall: unit variance,
    approximately Gaussian; after the band-pass, b is Gaussian to well within the model's
    accuracy). The mains term is read from one precomputed period (50 Hz at 2 kHz: 40 samples).
    """

    type = "emg_synthetic"
    domain = "emg"
    acquisition = True      # the subject: a replay plays its recorded outputs instead
    cache_data = True       # the band-pass design is scipy's: cached with the graph
    params = (
        Param("seed", "int", default=0, range="[0, inf)", doc="seed of the noise generator"),
        Param("activation", "data", default=DEFAULT_SCRIPT, doc=SEGMENT_HELP),
        Param("repeat", "bool", default=False, doc="repeat the script; otherwise hold its last level"),
        Param("emg_amplitude", "float", default=0.5, unit="V", range="[0, inf)",
              doc="g: RMS of the voluntary EMG at activation 1 (after the sensor's gain)"),
        Param("band", "vector", default=[20.0, 450.0], unit="Hz", range="(0, inf)",
              doc="[low, high] band of the voluntary EMG"),
        Param("band_order", "int", default=4, range="[1, 10]", doc="Butterworth order of the band-pass"),
        Param("stim_rate", "float", default=20.0, unit="Hz", range="(0, inf)", doc="stimulation frequency"),
        Param("pulse_offset", "int", default=0, unit="samples", range="[0, inf)",
              doc="sample index of the first pulse"),
        Param("coupling", "vector", default=1.0, range="[0, inf)",
              doc="how strongly each stimulation channel reaches the EMG electrode (one per stim element, or one)"),
        Param("artifact_spike", "float", default=0.2, unit="V/mA", range="[0, inf)", doc="A_s: spike per mA"),
        Param("artifact_tail", "float", default=0.04, unit="V/mA", range="[0, inf)", doc="A_t: tail start per mA"),
        Param("tail_tau", "float", default=0.003, unit="s", range="(0, inf)", doc="τ: tail time constant"),
        Param("mwave_amplitude", "float", default=0.4, unit="V", range="[0, inf)", doc="M: M-wave peak at full recruitment"),
        Param("mwave_latency", "float", default=0.004, unit="s", range="[0, inf)", doc="pulse to M-wave onset"),
        Param("mwave_duration", "float", default=0.01, unit="s", range="(0, inf)", doc="length of the M-wave"),
        Param("mwave_threshold", "float", default=4.0, unit="mA", range="[0, inf)", doc="I_th: recruitment starts"),
        Param("mwave_saturation", "float", default=20.0, unit="mA", range="(0, inf)", doc="I_sat: full recruitment"),
        Param("mains_amplitude", "float", default=0.02, unit="V", range="[0, inf)", doc="A_mains"),
        Param("mains_frequency", "float", default=50.0, unit="Hz", range="(0, inf)", doc="f_mains"),
        Param("noise", "float", default=0.01, unit="V", range="[0, inf)", doc="σ: sensor noise RMS"),
    )
    sample_time = "inherited from the stim input (the EMG rate)"

    @property
    def scripted(self) -> bool:
        return self.p.activation != "input"

    optional_ports = (DRIVE,)

    def ports(self):
        ins = [In("stim", doc="stimulation current per channel (held between pulses)", unit="mA")]
        if not self.scripted:
            ins.append(DRIVE)
        outs = [Out("out", width=1, doc="surface EMG", unit="V"),
                Out("activation", width=1, doc="ground truth: the activation a(k)"),
                Out("clean", width=1, doc="ground truth: the artifact-free voluntary EMG", unit="V")]
        return ins, outs

    def output_widths(self, in_widths):
        return {"out": 1, "activation": 1, "clean": 1}

    def check_widths(self, in_widths):
        w, c = in_widths["stim"], len(self.p.coupling)
        if c > 1 and w != c:
            return [("stim", f"width {w} does not fit a coupling of {c} entries", f"width {c}")]
        return []

    def check(self, ctx):
        fs = ctx.fs
        if self.scripted:
            activation_script(self.p.activation, fs)
        elif not isinstance(self.p.activation, str):
            raise ParamError("activation", f"expected {SEGMENT_HELP}", SEGMENT_HELP)
        if len(self.p.band) != 2 or not self.p.band[0] < self.p.band[1] < fs / 2:
            raise ParamError("band", f"{list(self.p.band)} Hz is not a band [low, high] below the "
                             f"Nyquist frequency {fs / 2:g} Hz", f"[low, high], 0 < low < high < {fs / 2:g} Hz")
        n = fs / self.p.stim_rate
        if abs(n - round(n)) > 1e-9 * n:
            raise ParamError("stim_rate", f"{self.p.stim_rate:g} Hz gives {n:.6g} samples between pulses "
                             f"at {fs:g} Hz, not a whole number", f"a rate dividing {fs:g} Hz")
        template = mwave_template(self.p.mwave_latency, self.p.mwave_duration, fs)
        if len(template) > round(n):
            raise ParamError("mwave_duration", f"the M-wave ({self.p.mwave_latency + self.p.mwave_duration:g} s "
                             "after the pulse) outlasts the stimulation period", f"latency + duration < {1 / self.p.stim_rate:g} s")
        if mains_table(self.p.mains_frequency, fs) is None:
            raise ParamError("mains_frequency", f"{self.p.mains_frequency:g} Hz does not repeat within "
                             f"{MAINS_PERIOD_MAX} samples at {fs:g} Hz", "a frequency f with f / rate a simple fraction, e.g. 50 or 60 Hz")
        if self.p.mwave_saturation <= self.p.mwave_threshold:
            raise ParamError("mwave_saturation", f"{self.p.mwave_saturation:g} mA is not above the threshold "
                             f"{self.p.mwave_threshold:g} mA", f"> {self.p.mwave_threshold:g} mA")

    def data(self, ctx):
        fs = ctx.fs
        sos, rms = _band_design(self.p.band[0], self.p.band[1], self.p.band_order, fs)
        width = ctx.in_widths["stim"]
        c = np.zeros(8)
        c[GAIN] = self.p.emg_amplitude / rms                   # g / RMS of the band-passed noise
        c[SPIKE], c[TAIL0] = self.p.artifact_spike, self.p.artifact_tail
        c[DECAY] = math.exp(-1.0 / (self.p.tail_tau * fs))     # the tail's decay per sample
        c[MWAVE], c[I_TH], c[I_SAT] = self.p.mwave_amplitude, self.p.mwave_threshold, self.p.mwave_saturation
        c[SIGMA] = self.p.noise
        return {
            "script": activation_script(self.p.activation, fs) if self.scripted else np.zeros(1),
            "scripted": self.scripted, "repeat": self.p.repeat,
            "sos": sos, "c": c,
            "n_s": int(round(fs / self.p.stim_rate)),
            "coupling": np.broadcast_to(self.p.coupling, (width,)).astype(np.float64),
            "template": mwave_template(self.p.mwave_latency, self.p.mwave_duration, fs),
            "mains": self.p.mains_amplitude * mains_table(self.p.mains_frequency, fs),
        }

    def state(self, ctx):
        """rng: the generator's 4 words; zi: the band-pass delays; white/band: its input and
        output sample; x: the artifact tail now and the amplitude of the running M-wave; m_i:
        the template sample the M-wave is at; phase: samples since the last pulse time, and
        the position in the mains period."""
        sos, _ = _band_design(self.p.band[0], self.p.band[1], self.p.band_order, ctx.fs)
        n_template = len(mwave_template(self.p.mwave_latency, self.p.mwave_duration, ctx.fs))
        n_s = int(round(ctx.fs / self.p.stim_rate))
        return {"rng": seed_state(self.p.seed), "zi": np.zeros((1, sos.shape[0], 2)),
                "white": np.zeros(1), "band": np.zeros(1), "x": np.zeros(2),
                "m_i": np.full(1, n_template, np.int64),
                "phase": np.array([-self.p.pulse_offset % n_s, 0], np.int64)}

    @compiled
    def step(k, script, scripted, repeat, drive, sos, c, n_s, coupling, template, mains,
             rng, zi, white, band, x, m_i, phase, stim, y, activation, clean):
        a = _activation(k, script, scripted, repeat, drive)
        white[0] = _noise(rng)
        sos_cascade(sos, zi, white, band)
        voluntary = c[GAIN] * a * band[0]
        # stimulation: a pulse every n_s samples at the commanded current
        tail, m_amp, i_m, p, q = x[0] * c[DECAY], x[1], m_i[0], phase[0], phase[1]
        artifact = 0.0
        if p == 0:
            current, recruited = _pulse(stim, coupling, c[I_TH], c[I_SAT])
            if current > 0.0:
                artifact = c[SPIKE] * current
                tail += c[TAIL0] * current
                m_amp = c[MWAVE] * recruited
                i_m = 0
        if i_m < template.size:
            artifact += m_amp * template[i_m]
            i_m += 1
        artifact += tail
        x[0], x[1], m_i[0] = tail, m_amp, i_m
        phase[0] = p + 1 if p + 1 < n_s else 0
        phase[1] = q + 1 if q + 1 < mains.size else 0
        y[0] = voluntary + artifact + mains[q] + c[SIGMA] * _noise(rng)
        activation[0] = a
        clean[0] = voluntary

@compiled_helper
def _pulse(stim, coupling, i_th, i_sat):
    """The current I reaching the electrode, Σ coupling·I_c, and the recruitment Σ coupling·r(I_c)
    (channels at 0 mA, or NaN, give no pulse)."""
    current, recruited = 0.0, 0.0
    for ch in range(stim.size):
        i = stim[ch]
        if i > 0.0:
            current += coupling[ch] * i
            recruited += coupling[ch] * min(max((i - i_th) / (i_sat - i_th), 0.0), 1.0)
    return current, recruited
