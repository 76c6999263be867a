"""EMG intent benchmark (issue 4): the emg_intent chain as one fused node against numpy/scipy.

Run:  python bench/emg_bench.py              (about a minute)
      python bench/emg_bench.py --repeats 9  (more repeats on a busy machine)

The chain of graphs/emg_intent.yaml (subject 1's profile), source to intensity law: the
synthetic subject's EMG under the stimulation it is commanded (band-limited noise, artifacts,
M-waves, mains, sensor noise), the 16-bit ADC, the comb filter, the envelope, α, the intent
threshold and the 20 Hz intensity law, whose command goes back to the subject one pulse later.
2 kHz, frames of 10 ms (20 samples), computed two ways in the same process, interleaved:

- the fused node: the engine's generated kernel, called frame by frame as the engine's frame
  loops call it (`Node.stepper()`: the kernel bound to the node's memory), the same through
  `Node.step` (its Python wrapper: I/O blocks, error attribution), and through `Session.run`
  with nothing tapped;
- numpy/scipy per frame: numpy expressions over the frame, `scipy.signal.sosfilt` with its
  state carried (`zi`) for the band-pass and the envelope, `lfilter` with `zi` for the artifact
  tail; what is sequential (the intent state machine, the law's one tick per pulse, the loop)
  is a check over the frame plus Python for the samples that need it.

Before timing, the numpy/scipy version is fed the very random numbers the node draws
(xoshiro256**, replayed) and must reproduce the node's α, currents and intent state; the
timed runs then draw their noise with numpy's own generator. Targets (issue 4): the fused node
at least 10,000× real time and 25× the numpy/scipy version. Figures are printed, not asserted.
"""
from __future__ import annotations

import argparse
import gc
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.validation import load_model  # noqa: E402
from pipeline.runtime import Session  # noqa: E402

GRAPH = ROOT / "graphs" / "emg_intent.yaml"
PROFILE = ROOT / "graphs" / "subjects" / "subject1.yaml"
FRAME = 20                 # 10 ms at 2 kHz
TARGETS = {"realtime": 10_000.0, "vs_numpy": 25.0}
CHECKED = ("chain.normalize.out", "chain.law.current", "chain.threshold.state")
IH_MEAN = 4 * 65535 / 2                                   # Irwin–Hall (n = 4) of 16-bit parts
IH_SCALE = 1.0 / math.sqrt(4 * (65536 ** 2 - 1) / 12)


# ============================================================================== the chain
def design(model) -> dict:
    """What the numpy/scipy version needs, from the graph's parameter values (the filters
    designed with scipy.signal.butter; the chain's structure asserted)."""
    from scipy.signal import butter, sosfilt
    blocks = {name: info for name, info in model.blocks.items()}
    expect = {"chain.emg_in.hold": "rate_transition", "chain.emg_in.subject": "emg_synthetic", "chain.emg_in.daq": "emg_source",
              "chain.comb": "comb_filter", "chain.env": "emg_envelope", "chain.normalize": "emg_normalize",
              "chain.threshold": "intent_threshold", "chain.law": "stim_intensity_law",
              "stimulator": "unit_delay"}
    assert {n: b.cls.type for n, b in blocks.items()} == expect, "the numpy version follows emg_intent.yaml"
    fs = model.base_rate
    subject, daq = blocks["chain.emg_in.subject"].inst, blocks["chain.emg_in.daq"].inst
    s, q = subject.p, daq.p
    assert daq.p.backend == "synthetic" and blocks["chain.env"].inst.p.method == "lowpass"
    band = butter(s.band_order, list(s.band), btype="bandpass", fs=fs, output="sos")
    impulse = np.zeros(int(4 * fs))
    impulse[0] = 1.0
    from blocks.emg.emg_synthetic import activation_script, mains_table, mwave_template
    from blocks.emg.stim_period import stimulation_period
    comb = blocks["chain.comb"].inst.p
    env = blocks["chain.env"].inst.p
    norm = blocks["chain.normalize"].inst.p
    thr = blocks["chain.threshold"].inst.p
    law = blocks["chain.law"].inst.p
    d = {
        "fs": fs, "seed": s.seed, "script": activation_script(s.activation, fs), "repeat": s.repeat,
        "band": band, "gain": s.emg_amplitude / math.sqrt(float(np.sum(sosfilt(band, impulse) ** 2))),
        "n_s": int(round(fs / s.stim_rate)), "offset": s.pulse_offset,
        "coupling": np.broadcast_to(s.coupling, (2,)).astype(float), "spike": s.artifact_spike,
        "tail0": s.artifact_tail, "decay": math.exp(-1.0 / (s.tail_tau * fs)),
        "template": mwave_template(s.mwave_latency, s.mwave_duration, fs), "mwave": s.mwave_amplitude,
        "i_th": s.mwave_threshold, "i_sat": s.mwave_saturation,
        "mains": s.mains_amplitude * mains_table(s.mains_frequency, fs), "sigma": s.noise,
        "adc_gain": q.gain, "fs_clip": q.full_scale, "lsb": 2 * q.full_scale / 2 ** q.bits if q.bits else 0.0,
        "comb_n": stimulation_period(comb.period, comb.stim_rate, fs),
        "env": butter(env.order, env.cutoff, fs=fs, output="sos"),
        "rest": float(norm.rest[0]), "top": float(norm.max[0]),
        "on": thr.level + thr.hysteresis / 2,     # the release edge sits the noise band below:
        "off": thr.level - max(thr.hysteresis / 2, thr.noise_band * thr.noise * thr.level),
        "dwell": int(round(thr.dwell * fs)),
        "k1": law.k1, "k2": law.k2, "level": law.level,
        "lo": np.broadcast_to(law.min_current, (2,)).astype(float),
        "hi": np.broadcast_to(law.max_current, (2,)).astype(float),
        "law_every": int(round(fs / law.frequency)),
    }
    assert d["law_every"] == d["n_s"] == d["comb_n"] and d["offset"] == 0 and d["n_s"] % FRAME == 0
    return d


class NumpyChain:
    """The chain per frame with numpy/scipy; state carried between frames."""

    def __init__(self, d, draws=None):
        from scipy.signal import lfilter, sosfilt
        self.d, self.sosfilt, self.lfilter = d, sosfilt, lfilter
        self.draws = draws              # (samples, 2) uint64 to replay the node's; None: numpy's own
        self.reset()

    def reset(self):
        d = self.d
        self.rng = np.random.default_rng(d["seed"])
        self.zi_band = np.zeros((d["band"].shape[0], 2))
        self.zi_env = np.zeros((d["env"].shape[0], 2))
        self.zi_tail = np.zeros(1)
        self.ring = np.zeros(d["comb_n"])            # the last N_s ADC samples
        self.held = 0.0                              # the envelope's last finite rectified sample
        self.m_amp, self.m_i = 0.0, len(d["template"])
        self.command = np.zeros(2)                   # the law's last command (delayed one pulse)
        self.applied = np.zeros(2)                   # what the subject is stimulated with now
        self.grasp, self.since = False, 0           # the first state lasts the dwell too
        self.nan_count = 0

    def activation(self, k):
        d, script = self.d, self.d["script"]
        n = script.size - 1
        if d["repeat"]:
            return script[k % n]
        return script[np.minimum(k, n)]

    def frame(self, k0, n, out):
        d = self.d
        k = np.arange(k0, k0 + n)
        # white noise: Irwin–Hall, the sum of four 16-bit parts of a 64-bit draw
        draws = (self.draws[k0:k0 + n] if self.draws is not None
                 else self.rng.integers(0, 2 ** 64, size=(n, 2), dtype=np.uint64, endpoint=False))
        parts = (draws[:, :, None] >> np.array([0, 16, 32, 48], dtype=np.uint64)) & np.uint64(0xFFFF)
        noise = (parts.sum(axis=2).astype(np.float64) - IH_MEAN) * IH_SCALE
        band, self.zi_band = self.sosfilt(d["band"], noise[:, 0], zi=self.zi_band)
        voluntary = d["gain"] * self.activation(k) * band
        # stimulation: at most one pulse per frame, at the command of the previous pulse
        pulses = np.flatnonzero((k - d["offset"]) % d["n_s"] == 0)
        impulses = np.zeros(n)
        spike = np.zeros(n)
        if pulses.size:
            self.applied = self.command.copy()       # unit delay at 20 Hz, held at 2 kHz
            current = recruited = 0.0
            for c in range(2):
                i = self.applied[c]
                if i > 0.0:
                    current += d["coupling"][c] * i
                    recruited += d["coupling"][c] * min(max((i - d["i_th"]) / (d["i_sat"] - d["i_th"]), 0.0), 1.0)
            if current > 0.0:
                p = pulses[0]
                spike[p] = d["spike"] * current
                impulses[p] = d["tail0"] * current
                self.m_amp, self.m_i = d["mwave"] * recruited, -p
        tail, self.zi_tail = self.lfilter([1.0], [1.0, -d["decay"]], impulses, zi=self.zi_tail)
        idx = self.m_i + np.arange(n)
        template = d["template"]
        live = (idx >= 0) & (idx < template.size)
        mwave = np.zeros(n)
        mwave[live] = self.m_amp * template[idx[live]]
        self.m_i += n
        artifact = spike + mwave + tail
        x = voluntary + artifact + d["mains"][k % d["mains"].size] + d["sigma"] * noise[:, 1]
        # the ADC
        x = d["adc_gain"] * x
        if d["lsb"] > 0:
            x = np.clip(np.round(x / d["lsb"]) * d["lsb"], -d["fs_clip"], d["fs_clip"] - d["lsb"])
        # comb filter (eq. 16): x(k − N_s) from the ring of the last N_s samples
        past = np.concatenate([self.ring, x])
        y = (x - past[:n]) / math.sqrt(2.0)
        self.ring = past[n:]
        # envelope: |y| with NaNs replaced by the last finite value, then the low-pass
        rect = np.abs(y)
        bad = ~np.isfinite(y)
        if bad.any():
            self.nan_count += int(bad.sum())
            for i in np.flatnonzero(bad):
                rect[i] = rect[i - 1] if i else self.held
        self.held = rect[-1]
        env, self.zi_env = self.sosfilt(d["env"], rect, zi=self.zi_env)
        env[bad] = np.nan
        alpha = np.clip((env - d["rest"]) / (d["top"] - d["rest"]), 0.0, 1.0)
        state = self.intent(alpha)
        # the law, once per pulse (eq. 26), on α at the pulse sample
        if pulses.size:
            a = alpha[pulses[0]]
            cmd = np.zeros(2)
            if np.isfinite(a):
                cmd[0] = d["k1"] * (a - d["level"]) if a > d["level"] else 0.0
                cmd[1] = d["k2"] * a if a < d["level"] else 0.0
                cmd = np.where(cmd < d["lo"], 0.0, np.minimum(cmd, d["hi"]))
            self.command = cmd
        out["alpha"][k0:k0 + n] = alpha
        out["state"][k0:k0 + n] = state
        if pulses.size:
            out["current"][(k0 + pulses[0]) // d["n_s"]] = self.command
        return n

    def intent(self, alpha):
        """The hysteresis/dwell state machine: vectorised unless a transition is possible."""
        d, n = self.d, len(alpha)
        settled = self.since >= d["dwell"]
        crossing = np.any(alpha > d["on"]) if not self.grasp else np.any(alpha < d["off"])
        if not crossing or (not settled and self.since + n <= d["dwell"]):
            self.since = min(self.since + n, d["dwell"])
            return np.full(n, self.grasp)
        state = np.empty(n, dtype=bool)
        for i, a in enumerate(alpha.tolist()):
            if self.since >= d["dwell"] and ((not self.grasp and a > d["on"]) or (self.grasp and a < d["off"])):
                self.grasp, self.since = not self.grasp, 1
            elif self.since < d["dwell"]:
                self.since += 1
            state[i] = self.grasp
        return state


def node_draws(seed, samples) -> np.ndarray:
    """The 64-bit numbers the synthetic subject draws (two per sample), replayed with its generator."""
    from numba import njit

    from blocks.signal.rng import next_u64, seed_state

    @njit
    def draw(state, out):
        for i in range(out.shape[0]):
            out[i, 0] = next_u64(state)
            out[i, 1] = next_u64(state)

    out = np.zeros((samples, 2), dtype=np.uint64)
    draw(seed_state(seed), out)
    return out


# ============================================================================== measuring
def timed(fn, *args) -> float:
    gc.disable()
    try:
        start = time.perf_counter()
        fn(*args)
        return time.perf_counter() - start
    finally:
        gc.enable()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=20.0, help="signal time per fused-node run")
    args = parser.parse_args()

    model = load_model(GRAPH, profile=str(PROFILE), frame=FRAME)
    d = design(model)
    fs = model.base_rate
    samples = int(args.seconds * fs)
    frames = samples // FRAME

    # 1. the same chain? the numpy version replaying the node's random numbers
    check = int(model.duration * fs)
    reference = Session(model, taps=list(CHECKED), frame=FRAME).run(check).signals
    out = {"alpha": np.zeros(check), "state": np.zeros(check, bool),
           "current": np.zeros((check // d["n_s"], 2))}
    replay = NumpyChain(d, node_draws(d["seed"], check))
    for k0 in range(0, check, FRAME):
        replay.frame(k0, FRAME, out)
    diffs = {"α": np.max(np.abs(out["alpha"] - reference["chain.normalize.out"])),
             "current": np.max(np.abs(out["current"] - reference["chain.law.current"]))}
    same_state = np.array_equal(out["state"], reference["chain.threshold.state"])
    print(f"1. same chain? numpy/scipy replaying the node's noise over {check / fs:g} s: "
          f"max |Δα| {diffs['α']:.2g}, max |Δcurrent| {diffs['current']:.2g} mA, "
          f"intent state {'identical' if same_state else 'DIFFERENT'}")
    if diffs["α"] > 1e-9 or diffs["current"] > 1e-7 or not same_state:
        sys.exit("the numpy/scipy version does not compute the same chain: no figures")

    # 2. speed, interleaved
    session = Session(model, taps=[], frame=FRAME)
    node = session.nodes["main"]
    numpy_chain = NumpyChain(d)
    np_frames = max(1, frames // 20)           # the slow version runs 1/20 of the signal
    np_out = {"alpha": np.zeros(np_frames * FRAME), "state": np.zeros(np_frames * FRAME, bool),
              "current": np.zeros((np_frames * FRAME // d["n_s"] + 1, 2))}

    def fused():
        node.reset()
        k0, step = 0, node.stepper()
        for _ in range(frames):
            k0 += step(k0, FRAME)

    def fused_step():
        node.reset()
        k0, step = 0, node.step
        for _ in range(frames):
            k0 += step(k0, FRAME)

    long_model = load_model(GRAPH, profile=str(PROFILE), frame=frames * FRAME)
    long_node = Session(long_model, taps=[], frame=frames * FRAME).nodes["main"]

    def one_frame():
        """The same kernel over the whole run in one call: its compute, without per-frame costs."""
        long_node.reset()
        long_node.step(0, frames * FRAME)

    def whole_session():
        session.reset()
        session.run(frames * FRAME, keep=False)

    def numpy_version():
        numpy_chain.reset()
        for i in range(np_frames):
            numpy_chain.frame(i * FRAME, FRAME, np_out)

    fused()                                     # warm up (compiled already; caches, pages)
    one_frame()
    numpy_version()
    t_fused, t_step, t_session, t_numpy, t_long = [], [], [], [], []
    for _ in range(args.repeats):
        t_fused.append(timed(fused) / (frames * FRAME))
        t_step.append(timed(fused_step) / (frames * FRAME))
        t_numpy.append(timed(numpy_version) / (np_frames * FRAME))
        t_session.append(timed(whole_session) / (frames * FRAME))
        t_long.append(timed(one_frame) / (frames * FRAME))
    rate = lambda ts: 1.0 / statistics.median(ts)
    best = lambda ts: 1.0 / min(ts)
    fused_rate, numpy_rate, session_rate = rate(t_fused), rate(t_numpy), rate(t_session)
    print(f"2. speed, {FRAME}-sample frames ({FRAME / fs * 1000:g} ms) at {fs:g} Hz, median (best) of {args.repeats}:")
    print(f"   fused node (Node.stepper per frame): {fused_rate / 1e6:5.2f} M samples/s "
          f"({best(t_fused) / 1e6:.2f})  = {fused_rate / fs:9,.0f}× real time "
          f"(target ≥ {TARGETS['realtime']:,.0f}×)")
    print(f"   fused node (Node.step per frame):  {rate(t_step) / 1e6:7.2f} M samples/s "
          f"({best(t_step) / 1e6:.2f})  = {rate(t_step) / fs:9,.0f}× real time")
    print(f"   fused node via Session.run:        {session_rate / 1e6:7.2f} M samples/s "
          f"({best(t_session) / 1e6:.2f})  = {session_rate / fs:9,.0f}× real time")
    print(f"   numpy/scipy per frame:             {numpy_rate / 1e6:7.4f} M samples/s "
          f"({best(t_numpy) / 1e6:.4f})  = {numpy_rate / fs:9,.1f}× real time")
    long_rate = rate(t_long)
    print(f"   the kernel in one {args.seconds:g} s frame:    {long_rate / 1e6:7.2f} M samples/s "
          f"({best(t_long) / 1e6:.2f})  = {long_rate / fs:9,.0f}× real time  (compute only)")
    ratio = fused_rate / numpy_rate
    print(f"   ratio fused / numpy:               {ratio:7.1f}×  (target ≥ {TARGETS['vs_numpy']:g}×)")
    per_frame = (statistics.median(t_fused) - statistics.median(t_long)) * FRAME
    print(f"   per sample: fused {statistics.median(t_fused) * 1e9:.0f} ns, of which "
          f"{statistics.median(t_long) * 1e9:.0f} ns compute and {per_frame * 1e6:.2f} µs per frame call "
          f"(the kernel's prologue and numba's dispatch); numpy/scipy {statistics.median(t_numpy) * 1e9:.0f} ns")
    met = fused_rate / fs >= TARGETS["realtime"] and ratio >= TARGETS["vs_numpy"]
    print(f"targets {'met' if met else 'NOT met'}")


if __name__ == "__main__":
    main()
