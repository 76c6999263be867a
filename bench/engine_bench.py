"""Engine benchmark (issue 2): the fused node against a hand-written numba loop and numpy/scipy.

Run:  python bench/engine_bench.py            (about 2–3 minutes)
      python bench/engine_bench.py --quick    (fewer repeats, no cold compiles)

One graph, bench/engine_20_blocks.yaml (20 basic blocks, 20 kHz, 1 ms frames of 20 samples),
computed four ways in the same process, interleaved and repeated (the machine is shared):

- the fused node: the engine's generated kernel, called per frame through `Node.step`
  (and raw, through the kernel function itself; and through `Session.run`);
- the same computation as one hand-written @njit loop over a frame, state carried between
  calls: the practical limit;
- per-frame numpy/scipy calls with the filter state carried (`zi`), the feedback loop per sample;
- then the Python-side cost of one frame call, and the start-up of `rehabflow run` (warm cache
  and cold compile) in fresh processes, with a breakdown of where the time goes.

Every variant's output (the `torque` signal) is checked against the fused node's before any
figure is printed. See bench/README.md for what each line measures.
"""
from __future__ import annotations

import argparse
import gc
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.validation import load_model  # noqa: E402
from pipeline.runtime import Session  # noqa: E402

GRAPH = ROOT / "bench" / "engine_20_blocks.yaml"
FRAME = 20                 # samples per frame (1 ms at 20 kHz): the frame
OUTPUT = "torque.out"      # the graph's output: every variant produces it per frame

TARGETS = {"vs_hand": 0.50, "vs_numpy": 20.0, "call_us": 5.0, "warm_s": 1.5, "cold_s": 10.0}


# =============================================================================== the graph
def block_params(model) -> dict:
    """The parameters of the graph's blocks, by block name (read from the loaded graph so that
    the hand-written versions follow an edit of the YAML; their structure is asserted below)."""
    return {name: info.inst.p for name, info in model.blocks.items()}


def design(model) -> dict:
    """Everything the hand-written versions need, derived independently of the engine:
    the filters designed with scipy.signal.butter from the graph's parameter values."""
    from scipy.signal import butter
    p = block_params(model)
    fs = float(model.base_rate)
    expect = {"muscle": "sine_wave", "hum": "sine_wave", "drift": "sine_wave", "mix": "sum",
              "offset": "constant", "raw": "sum", "hp": "butter_highpass", "band": "butter_bandpass",
              "pre": "gain", "ref": "butter_lowpass", "error": "sum", "kp": "gain", "ki": "gain",
              "acc": "sum", "acc_z": "unit_delay", "u": "sum", "plant": "sos_filter",
              "actuator": "butter_lowpass", "y_z": "unit_delay", "torque": "gain"}
    got = {name: info.cls.type for name, info in model.blocks.items()}
    assert got == expect, f"the hand-written versions follow {GRAPH.name}; update them with it"
    d = {"fs": fs}
    d["sines"] = [(p[b].amplitude, 2.0 * math.pi * p[b].frequency, p[b].phase, p[b].bias)
                  for b in ("muscle", "hum", "drift")]
    d["offset"] = float(p["offset"].value[0])
    d["hp"] = butter(p["hp"].order, p["hp"].cutoff, btype="highpass", fs=fs, output="sos")
    d["band"] = butter(p["band"].order, [p["band"].low, p["band"].high], btype="bandpass", fs=fs,
                       output="sos")
    d["ref"] = butter(p["ref"].order, p["ref"].cutoff, btype="lowpass", fs=fs, output="sos")
    d["plant"] = np.asarray(p["plant"].sos, dtype=float)
    d["actuator"] = butter(p["actuator"].order, p["actuator"].cutoff, btype="lowpass", fs=fs,
                           output="sos")
    for name in ("pre", "kp", "ki", "torque"):
        d[name] = float(p[name].gain[0])
    sections = {f: d[f].shape[0] for f in ("hp", "band", "ref", "plant", "actuator")}
    assert sections == {"hp": 1, "band": 2, "ref": 1, "plant": 1, "actuator": 1}, sections
    assert p["mix"].signs == "+++" and p["raw"].signs == "++" and p["error"].signs == "+-"
    assert p["acc"].signs == "++" and p["u"].signs == "++"
    return d


# ==================================================================== hand-written numba loop
# The practical limit: the same 20 blocks written out by hand as one loop over a frame, every
# constant in a register, the state in locals, scalars everywhere (the engine's blocks are
# width-generic). Coefficients in one array `c`, state in one array `z`, like a careful author
# would pack them; called per frame exactly like the node's kernel.
SOS_FILTERS = ("hp", "band", "ref", "plant", "actuator")   # 6 sections in this order
N_SECTIONS = 6


def pack_coefficients(d) -> np.ndarray:
    c = [d["fs"]]
    for amplitude, omega, phase, bias in d["sines"]:
        c += [amplitude, omega, phase, bias]
    c += [d["offset"], d["pre"], d["kp"], d["ki"], d["torque"]]
    for f in SOS_FILTERS:
        for row in d[f]:
            c += [row[0], row[1], row[2], row[4], row[5]]   # b0 b1 b2 a1 a2 (a0 = 1)
    return np.asarray(c, dtype=np.float64)


def hand_state() -> np.ndarray:
    """Two delays per section, then acc_z and y_z: all at rest, like the graph's blocks."""
    return np.zeros(2 * N_SECTIONS + 2)


@njit(inline="always")
def _section(c, s, x, z):
    """One transposed-direct-form-II section, as sosfilt (and the sos blocks) evaluate it."""
    o = 18 + 5 * s
    y = c[o] * x + z[2 * s]
    z[2 * s] = c[o + 1] * x - c[o + 3] * y + z[2 * s + 1]
    z[2 * s + 1] = c[o + 2] * x - c[o + 4] * y
    return y


@njit(cache=True, error_model="numpy", nogil=True, boundscheck=False)
def hand_frame(n, k0, c, z, out):
    fs = c[0]
    a0, w0, p0, o0 = c[1], c[2], c[3], c[4]
    a1, w1, p1, o1 = c[5], c[6], c[7], c[8]
    a2, w2, p2, o2 = c[9], c[10], c[11], c[12]
    offset, pre, kp, ki, torque = c[13], c[14], c[15], c[16], c[17]
    zl = z[:2 * N_SECTIONS].copy()       # filter delays in a local (stack) array
    acc_z = z[2 * N_SECTIONS]
    y_z = z[2 * N_SECTIONS + 1]
    for i in range(n):
        k = k0 + i
        muscle = a0 * math.sin(w0 * (k / fs) + p0) + o0
        hum = a1 * math.sin(w1 * (k / fs) + p1) + o1
        drift = a2 * math.sin(w2 * (k / fs) + p2) + o2
        raw = muscle + hum + drift + offset
        x = _section(c, 0, raw, zl)                  # hp
        x = _section(c, 1, x, zl)                    # band, two sections
        x = _section(c, 2, x, zl)
        r = _section(c, 3, pre * x, zl)              # ref
        e = r - y_z                                     # error
        acc = ki * e + acc_z                            # integrator: sum + unit delay
        u = kp * e + acc
        y = _section(c, 5, _section(c, 4, u, zl), zl)   # plant, actuator
        out[i] = torque * y
        acc_z = acc                                     # unit delays: update after outputs
        y_z = y
    z[:2 * N_SECTIONS] = zl
    z[2 * N_SECTIONS] = acc_z
    z[2 * N_SECTIONS + 1] = y_z
    return n


# ============================================================================ numpy/scipy
class NumpyBaseline:
    """Per frame: numpy for the sources, gains and sums; one scipy call per filter with its
    state carried (`zi`). The loop error → PI → plant → actuator → unit delay → error cannot be
    vectorised over a frame (each sample needs the previous sample's output), so it runs per
    sample: `loop` chooses how (see bench/README.md)."""

    def __init__(self, d, filt: str = "lfilter", loop: str = "python"):
        from scipy import signal
        self.d, self.filt, self.loop = d, filt, loop
        self.sosfilt, self.lfilter = signal.sosfilt, signal.lfilter
        self.sections = {f: [(row[:3].copy(), row[3:].copy()) for row in d[f]] for f in SOS_FILTERS}
        self.plant_loop = [tuple(float(v) for v in (row[0], row[1], row[2], row[4], row[5]))
                           for f in ("plant", "actuator") for row in d[f]]
        if loop == "closed":
            self.closed = closed_loop_sos(d)
        self.reset()

    def reset(self):
        self.z = {f: np.zeros((self.d[f].shape[0], 2)) for f in SOS_FILTERS}
        self.zs = {f: [np.zeros(2) for _ in self.d[f]] for f in SOS_FILTERS}
        self.acc_z = 0.0
        self.y_z = 0.0
        self.z_plant = [0.0] * 4        # plant and actuator delays, as Python floats
        if self.loop == "closed":
            self.z_closed = np.zeros((self.closed.shape[0], 2))

    def filter(self, name, x):
        if self.filt == "sosfilt":      # the filter as one call, bit-identical to the blocks
            y, self.z[name] = self.sosfilt(self.d[name], x, zi=self.z[name])
            return y
        zs = self.zs[name]              # lfilter per section: the same recurrence, cheaper call
        for s, (b, a) in enumerate(self.sections[name]):
            x, zs[s] = self.lfilter(b, a, x, zi=zs[s])
        return x

    def frame(self, k0, n, out):
        r = self.chain(self.sources(k0, n))
        self.close_loop(r, out)
        return n

    def sources(self, k0, n):
        """The three sine waves, the sum and the offset, vectorised over the frame."""
        d = self.d
        t = np.arange(k0, k0 + n) / d["fs"]
        raw = np.zeros(n)
        for amplitude, omega, phase, bias in d["sines"]:
            raw += amplitude * np.sin(omega * t + phase) + bias
        raw += d["offset"]
        return raw

    def chain(self, raw):
        """High-pass, band-pass, gain, low-pass: one scipy call per filter (or section)."""
        x = self.filter("hp", raw)
        x = self.filter("band", x)
        return self.filter("ref", self.d["pre"] * x)

    def close_loop(self, r, out):
        n = len(r)
        if self.loop == "python":
            self._loop_python(r, out)
        elif self.loop == "scipy":
            self._loop_scipy(r, out)
        else:
            y, self.z_closed = self.sosfilt(self.closed, r, zi=self.z_closed)
            out[:n] = y

    def _loop_python(self, r, out):
        """The loop in Python floats: the filters' recurrences written out (fastest per sample)."""
        kp, ki, gain = self.d["kp"], self.d["ki"], self.d["torque"]
        (b0, b1, b2, a1, a2), (c0, c1, c2, d1, d2) = self.plant_loop
        z0, z1, w0, w1 = self.z_plant
        acc_z, y_z = self.acc_z, self.y_z
        ys = []
        for ri in r.tolist():
            e = ri - y_z
            acc = ki * e + acc_z
            u = kp * e + acc
            p = b0 * u + z0
            z0 = b1 * u - a1 * p + z1
            z1 = b2 * u - a2 * p
            y = c0 * p + w0
            w0 = c1 * p - d1 * y + w1
            w1 = c2 * p - d2 * y
            ys.append(gain * y)
            acc_z, y_z = acc, y
        out[:len(ys)] = ys
        self.z_plant = [z0, z1, w0, w1]
        self.acc_z, self.y_z = acc_z, y_z

    def _loop_scipy(self, r, out):
        """The loop with one scipy call per filter per sample (what a literal port does)."""
        kp, ki, gain = self.d["kp"], self.d["ki"], self.d["torque"]
        u = np.zeros(1)
        for i in range(len(r)):
            e = r[i] - self.y_z
            acc = ki * e + self.acc_z
            u[0] = kp * e + acc
            y = self.filter("actuator", self.filter("plant", u))
            out[i] = gain * y[0]
            self.acc_z, self.y_z = acc, float(y[0])


def closed_loop_sos(d) -> np.ndarray:
    """The loop rewritten as one transfer function from the reference r to the torque,
    T(z) = K·G·C / (1 + z⁻¹·G·C), G = plant·actuator, C = kp + ki/(1 − z⁻¹). Exact algebra but
    different arithmetic: agrees with the graph to rounding only, and only because every block
    in the loop is linear (a saturation would make it impossible)."""
    from scipy.signal import sos2tf, tf2sos
    bg, ag = sos2tf(np.vstack([d["plant"], d["actuator"]]))
    bc, ac = np.array([d["kp"] + d["ki"], -d["kp"]]), np.array([1.0, -1.0])
    bl, al = np.convolve(bg, bc), np.convolve(ag, ac)
    den = np.zeros(max(len(al), len(bl) + 1))
    den[:len(al)] += al
    den[1:len(bl) + 1] += bl
    return tf2sos(d["torque"] * bl, den)


# ============================================================================== measuring
# The clock of the in-process measurements. By default this thread's CPU time: on a machine
# shared with other busy processes, time spent descheduled would otherwise be charged to
# whichever variant was running (more often to the longer slices); `--clock wall` for wall time.
CLOCK = {"cpu": time.thread_time, "wall": time.perf_counter}
clock = CLOCK["cpu"]


def timed(fn, *args) -> float:
    gc.disable()
    try:
        start = clock()
        fn(*args)
        return clock() - start
    finally:
        gc.enable()


def spread(values) -> str:
    return f"{min(values):.3g}–{max(values):.3g}"


class Variants:
    """The ways of computing the graph's output, each: reset, then run `frames` frames."""

    def __init__(self, model, d):
        self.model, self.d = model, d
        self.session = Session(model, taps=[OUTPUT], frame=FRAME)
        self.node = self.session.nodes["main"]
        self.port = self.node.outputs[0]
        self.c = pack_coefficients(d)
        self.z = hand_state()
        self.out = np.zeros(FRAME)
        self.np_sos = NumpyBaseline(d, "sosfilt")
        self.np_lf = NumpyBaseline(d, "lfilter")
        self.np_scipy_loop = NumpyBaseline(d, "lfilter", loop="scipy")
        self.np_closed = NumpyBaseline(d, "lfilter", loop="closed")

    # -- fused node
    def node_step(self, frames):
        node, k0 = self.node, 0
        node.reset()
        step = node.step
        for _ in range(frames):
            k0 += step(k0, FRAME)

    def kernel_raw(self, frames):
        node, k0 = self.node, 0
        node.reset()
        fn = node.stepper()            # the kernel bound to the node's memory block
        for _ in range(frames):
            k0 += fn(k0, FRAME)

    def session_run(self, frames):
        self.session.run(frames * FRAME)

    # -- the whole run in one call (no per-frame call at all)
    def prepare_one_call(self, frames):
        self.big = Session(self.model, taps=[OUTPUT], frame=frames * FRAME).nodes["main"]
        self.big_out = np.zeros(frames * FRAME)

    def kernel_one_call(self, frames):
        big = self.big
        big.reset()
        big.stepper()(0, frames * FRAME)

    def hand_one_call(self, frames):
        self.z[:] = 0.0
        hand_frame(frames * FRAME, 0, self.c, self.z, self.big_out)

    # -- hand-written
    def hand(self, frames):
        z, c, out = self.z, self.c, self.out
        z[:] = 0.0
        k0 = 0
        for _ in range(frames):
            k0 += hand_frame(FRAME, k0, c, z, out)

    # -- numpy/scipy
    def _numpy(self, baseline, frames):
        baseline.reset()
        k0, out = 0, self.out
        for _ in range(frames):
            k0 += baseline.frame(k0, FRAME, out)

    def numpy_sosfilt(self, frames):
        self._numpy(self.np_sos, frames)

    def numpy_lfilter(self, frames):
        self._numpy(self.np_lf, frames)

    def numpy_scipy_loop(self, frames):
        self._numpy(self.np_scipy_loop, frames)

    def numpy_closed(self, frames):
        self._numpy(self.np_closed, frames)

    # -- outputs, for the agreement check
    def outputs(self, name, frames):
        """The torque signal of `frames` frames computed by variant `name`."""
        out = np.zeros(frames * FRAME)
        k0 = 0
        if name in ("node", "kernel"):
            self.node.reset()
            for f in range(frames):
                self.node.step(k0, FRAME)
                out[k0:k0 + FRAME] = self.node.drain(self.port)[:, 0]
                k0 += FRAME
        elif name == "session":
            out[:] = self.session.run(frames * FRAME).signals[OUTPUT]
        elif name == "hand":
            self.z[:] = 0.0
            for f in range(frames):
                k0 += hand_frame(FRAME, k0, self.c, self.z, out[k0:k0 + FRAME])
        elif name == "hand_one_call":
            self.z[:] = 0.0
            hand_frame(frames * FRAME, 0, self.c, self.z, out)
        else:
            baseline = {"numpy_sosfilt": self.np_sos, "numpy_lfilter": self.np_lf,
                        "numpy_scipy_loop": self.np_scipy_loop, "numpy_closed": self.np_closed}[name]
            baseline.reset()
            for f in range(frames):
                k0 += baseline.frame(k0, FRAME, out[k0:k0 + FRAME])
        return out


def agreement(reference, other) -> str:
    if reference.tobytes() == other.tobytes():
        return "bit-identical"
    if np.array_equal(reference, other):
        return "equal (signed zeros differ)"
    err = np.max(np.abs(reference - other))
    rel = err / np.max(np.abs(reference))
    return f"max |diff| {err:.2e} ({rel:.1e} of max |y|)"


def check_agreement(v: Variants, frames: int) -> dict:
    reference = v.outputs("node", frames)
    assert np.max(np.abs(reference)) > 1e-3, "the benchmark graph's output is (nearly) zero"
    results = {}
    for name in ("session", "hand", "hand_one_call", "numpy_sosfilt", "numpy_lfilter",
                 "numpy_scipy_loop", "numpy_closed"):
        n = frames if name != "numpy_scipy_loop" else min(frames, 200)
        results[name] = agreement(reference[:n * FRAME], v.outputs(name, n))
    # the hand-written state after the run is the node's, block by block
    v.outputs("hand", frames)
    node = v.node
    zi = np.concatenate([node.state_of(b)["zi"].ravel() for b in SOS_FILTERS])
    states = np.concatenate([zi, node.state_of("acc_z")["x"], node.state_of("y_z")["x"]])
    results["hand_state"] = agreement(states, v.z)
    return results


def throughput(v: Variants, repeats: int, seconds_of_signal: float) -> dict:
    """Samples per second of each variant, `repeats` times: the variants interleaved in short
    slices (their order rotating every repeat) so that the load of other processes falls on
    all of them alike; entry i of every list comes from repeat i, for ratios side by side."""
    frames = int(seconds_of_signal * v.model.base_rate / FRAME)
    plan = {  # variant: frames per repeat (the slow ones run less signal, same samples/s)
        "node": frames, "kernel": frames, "session": frames, "hand": frames,
        "numpy_lfilter": frames // 10, "numpy_sosfilt": frames // 10,
        "numpy_closed": frames // 10, "numpy_scipy_loop": max(frames // 200, 5)}
    plan.update(kernel_one_call=frames, hand_one_call=frames)
    v.prepare_one_call(frames)
    fns = {"node": v.node_step, "kernel": v.kernel_raw, "session": v.session_run, "hand": v.hand,
           "numpy_lfilter": v.numpy_lfilter, "numpy_sosfilt": v.numpy_sosfilt,
           "numpy_closed": v.numpy_closed, "numpy_scipy_loop": v.numpy_scipy_loop,
           "kernel_one_call": v.kernel_one_call, "hand_one_call": v.hand_one_call}
    for name, fn in fns.items():  # warm-up: first calls, caches, allocations
        fn(min(plan[name], 50))
    rates = {name: [] for name in fns}
    names = list(fns)
    for rep in range(repeats):
        order = names[rep % len(names):] + names[:rep % len(names)]
        for name in order:
            seconds = timed(fns[name], plan[name])
            rates[name].append(plan[name] * FRAME / seconds)
    return rates


def numpy_parts(v: Variants, repeats: int, frames: int = 1000) -> dict:
    """µs per frame of each part of the lfilter baseline, for the same frames."""
    b = v.np_lf
    b.reset()
    raws = [b.sources(f * FRAME, FRAME) for f in range(frames)]
    refs = [b.chain(raw) for raw in raws]
    out = v.out
    parts = {"sources (3 × np.sin, sums)": lambda: [b.sources(f * FRAME, FRAME) for f in range(frames)],
             "filters (4 lfilter calls: hp, band × 2, ref)": lambda: [b.chain(raw) for raw in raws],
             "feedback loop (20 samples in Python floats)": lambda: [b.close_loop(r, out) for r in refs]}
    result = {name: [] for name in parts}
    for _ in range(repeats):
        for name, fn in parts.items():
            result[name].append(timed(fn) / frames * 1e6)
    return result


# ============================================================== Python-side cost of a call
TRIVIAL = {"graph": "trivial", "rate": 20000, "frame": 1,
           "blocks": {"one": {"type": "constant", "value": 1.0}, "k": {"type": "gain", "gain": 2.0}},
           "wires": ["one -> k"]}


@njit(cache=True)
def _noop(M, k0, n):
    return n


def per_call(fn, args, calls: int, repeats: int) -> list:
    """µs per call of fn(*args), `calls` calls per repeat."""
    out = []
    for _ in range(repeats):
        gc.disable()
        start = clock()
        for _ in range(calls):
            fn(*args)
        out.append((clock() - start) / calls * 1e6)
        gc.enable()
    return out


def call_costs(model, repeats: int) -> dict:
    trivial = Session(load_model(TRIVIAL), taps=[], frame=1)
    tnode = trivial.nodes["main"]
    full = Session(model, taps=[OUTPUT], frame=FRAME)
    fnode = full.nodes["main"]
    calls = 5000
    lines = {}
    args = (tnode.M, 0, 0)
    cases = [
        ("noop njit, same 3 arguments (dispatch floor)", _noop, args),
        ("trivial graph: kernel(n=0)", tnode.stepper(), (0, 0)),
        ("trivial graph: Node.step(k0, 0)", tnode.step, (0, 0)),
        ("trivial graph: Node.step(k0, 1)", tnode.step, (0, 1)),
        ("20-block graph: kernel(n=0)", fnode.stepper(), (0, 0)),
        ("20-block graph: Node.step(k0, 0)", fnode.step, (0, 0)),
        ("hand-written: hand_frame(n=0)", hand_frame, (0, 0, np.zeros(48), hand_state(), np.zeros(1))),
    ]
    for label, fn, a in cases:   # first dispatch outside the timing
        fn(*a)
    # Session's per-frame overhead: a run of 1-sample frames of the trivial graph, no tap / a tap
    tapped = Session(load_model(TRIVIAL), taps=["k.out"], frame=1)
    frames = 5000
    for label, session in (("trivial graph: Session.run per frame, no tap", trivial),
                           ("trivial graph: Session.run per frame, one tap", tapped)):
        session.run(10)
        cases.append((label, lambda s=session: timed(s.run, frames) / frames * 1e6, ()))
    results = {label: [] for label, _, _ in cases}
    for rep in range(3 * repeats):   # short slices, interleaved, many of them
        for label, fn, a in cases:
            if label.startswith("trivial graph: Session"):
                results[label].append(fn())
            else:
                results[label] += per_call(fn, a, calls, 1)
    lines.update(results)
    return lines


# ================================================================================= start-up
FIRST_SAMPLE = """\
import sys, time
from pipeline.cli import main
status = main(["run", {graph!r}, "--duration", "0.001"])
print("FIRST_SAMPLE_DONE", time.time(), time.process_time(), status, flush=True)
"""

BREAKDOWN = """\
import time, json
t = [("python start", time.time(), time.process_time())]
def mark(label):
    t.append((label, time.time(), time.process_time()))
import numpy; mark("import numpy")
import numba; mark("import numba")
import click, pipeline.cli; mark("import click + pipeline.cli")
from pipeline.validation import load_model; from pipeline.runtime import Node; mark("import pipeline (model, runtime)")
from pipeline.registry import load_library; load_library(); mark("import the block library (every blocks/ module)")
model = load_model({graph!r}); mark("load + validate the graph")
from pipeline.compiler import plan_node, load_kernel
import sys
plan = plan_node(model, "main", [], model.frame)
mark("plan the node (data(), state(): filter designs; cached ones skip scipy)"
     + (" (scipy.signal imported)" if "scipy.signal" in sys.modules else ""))
import sys; sys.path.insert(0, {cache!r}); import tiny_numba
tiny_numba.f(1.0); mark("numba start-up: first call of a tiny cached function")
kernel = load_kernel(plan.source, plan.block_classes())
mark("load the kernel (import its module + numba cache or compile)")
node = Node(plan, kernel); mark("build the node (pools)")
node.step(0, model.frame); mark("first frame (first dispatch)")
print("BREAKDOWN", json.dumps({{"steps": t, "kernel_seconds": kernel.seconds, "cached": kernel.cached}}))
"""

TINY_NUMBA = """\
from numba import njit


@njit(cache=True)
def f(x):
    return x + 1.0
"""


def child_env(cache: Path) -> dict:
    env = dict(os.environ, REHABFLOW_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    env.pop("NUMBA_CACHE_DIR", None)
    return env


def run_first_sample(cache: Path) -> tuple[float, float, str]:
    """(wall seconds from spawning `python` to the end of the first frame of `rehabflow run`,
    the CPU seconds the child used until then, what the run said of its kernels)."""
    code = FIRST_SAMPLE.format(graph=str(GRAPH))
    start = time.time()
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=child_env(cache),
                          capture_output=True, text=True)
    m = re.search(r"FIRST_SAMPLE_DONE ([0-9.]+) ([0-9.]+) (\d+)", proc.stdout)
    if proc.returncode != 0 or not m or m.group(3) != "0":
        raise RuntimeError(f"rehabflow run failed:\n{proc.stdout}\n{proc.stderr}")
    kernels = re.search(r"kernels (from cache|compiled in [0-9.]+ s)", proc.stdout)
    return float(m.group(1)) - start, float(m.group(2)), kernels.group(1) if kernels else "?"


def run_breakdown(cache: Path) -> dict:
    """One process through the run path step by step, with a timestamp after each step. A tiny
    cached numba function runs first so that numba's own start-up (LLVM initialisation, cache
    machinery) is separated from loading or compiling the kernel."""
    cache.mkdir(parents=True, exist_ok=True)
    tiny = cache / "tiny_numba.py"
    if not tiny.exists():
        tiny.write_text(TINY_NUMBA)
        subprocess.run([sys.executable, "-c", "import tiny_numba; tiny_numba.f(1.0)"], cwd=cache,
                       env=child_env(cache), check=True)   # fill its cache: warm = warm for both
    code = BREAKDOWN.format(graph=str(GRAPH), cache=str(cache))
    start = time.time()
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=child_env(cache),
                          capture_output=True, text=True)
    m = re.search(r"BREAKDOWN (.*)", proc.stdout)
    if proc.returncode != 0 or not m:
        raise RuntimeError(f"breakdown failed:\n{proc.stdout}\n{proc.stderr}")
    data = json.loads(m.group(1))
    first = data["steps"][0]
    steps = [("interpreter start-up (spawn → first line)", first[1] - start, first[2])]
    for (_, wall0, cpu0), (label, wall, cpu) in zip(data["steps"], data["steps"][1:]):
        steps.append((label, wall - wall0, cpu - cpu0))
    steps.insert(-2, ("   of which numba's cache load or compile (load_kernel's seconds)",
                      data["kernel_seconds"], None))
    data["steps"] = steps
    data["total"] = sum(s[1] for s in steps if not s[0].startswith("   "))
    data["total_cpu"] = sum(s[2] for s in steps if not s[0].startswith("   "))
    return data


IMPORT_NAMES = ("numpy", "numba", "llvmlite.binding", "click", "yaml", "pipeline.cli",
                "pipeline.validation", "scipy", "scipy.signal")


def import_times(cache: Path) -> list:
    """`python -X importtime` of the run path's imports: cumulative time of each package where it
    is first imported (nested: numba's includes llvmlite's), and the block modules' own time."""
    code = ("import pipeline.cli; from pipeline.validation import load_model; "
            "from pipeline.runtime import Session; from pipeline.registry import load_library; "
            "load_library(); import scipy.signal")
    proc = subprocess.run([sys.executable, "-X", "importtime", "-c", code], cwd=ROOT,
                          env=child_env(cache), capture_output=True, text=True)
    found, blocks_self = {}, 0.0
    for line in proc.stderr.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)", line)
        if not m:
            continue
        name = m.group(4)
        if name in IMPORT_NAMES and name not in found:
            found[name] = int(m.group(2)) / 1e6
        if name.startswith("blocks."):
            blocks_self += int(m.group(1)) / 1e6
    rows = [(name, found[name]) for name in IMPORT_NAMES if name in found]
    rows.append(("blocks.* (every block module, own time)", blocks_self))
    return rows


def startup(warm_repeats: int, cold_repeats: int) -> dict:
    """Warm runs (a filled cache) and cold runs (a fresh empty cache each), interleaved:
    two warm runs, one cold, and so on. A first cold run fills the warm cache."""
    root = Path(tempfile.mkdtemp(prefix="rehabflow-bench-"))
    try:
        warm_dir = root / "warm"
        first = run_first_sample(warm_dir)
        runs = {"warm": [], "cold": [first[:2]] if cold_repeats else []}
        order = []
        for i in range(max(warm_repeats, 2 * (cold_repeats - 1))):
            if i < warm_repeats:
                order.append("warm")
            if i % 2 == 1 and len([o for o in order if o == "cold"]) < cold_repeats - 1:
                order.append("cold")
        for i, what in enumerate(order):
            wall, cpu, kind = run_first_sample(warm_dir if what == "warm" else root / f"cold{i}")
            expected = "from cache" if what == "warm" else "compiled"
            assert kind.startswith(expected), f"a {what} run's kernels were not {expected}: {kind}"
            runs[what].append((wall, cpu))
        return {"warm": runs["warm"], "cold": runs["cold"],
                "breakdown_warm": run_breakdown(warm_dir),
                "breakdown_cold": run_breakdown(root / "cold_breakdown") if cold_repeats else None,
                "imports": import_times(warm_dir)}
    finally:
        shutil.rmtree(root, ignore_errors=True)


# ================================================================================== report
def verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, no cold compiles")
    ap.add_argument("--repeats", type=int, default=None, help="throughput repeats (default 9)")
    ap.add_argument("--no-startup", action="store_true", help="skip the start-up subprocesses")
    ap.add_argument("--clock", choices=sorted(CLOCK), default="cpu",
                    help="in-process timings: this thread's CPU time (default) or wall time")
    args = ap.parse_args(argv)
    global clock
    clock = CLOCK[args.clock]
    repeats = args.repeats or (5 if args.quick else 21)
    signal_seconds = 0.5 if args.quick else 2.0   # per repeat and variant (slow ones: less)

    model = load_model(GRAPH)
    d = design(model)
    print(f"rehabflow engine benchmark: {GRAPH.relative_to(ROOT)}: {len(model.blocks)} blocks, "
          f"{model.base_rate:g} Hz, frame {FRAME} samples ({FRAME / model.base_rate * 1e3:g} ms); "
          f"output {OUTPUT}")
    print(f"python {sys.version.split()[0]}, numba {__import__('numba').__version__}, "
          f"numpy {np.__version__}, scipy {__import__('scipy').__version__}, "
          f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; in-process clock: {args.clock} time")
    v = Variants(model, d)

    print("\n1. Same output? (torque, 2 s of signal = 2000 frames, against the fused node)")
    for name, text in check_agreement(v, 2000).items():
        print(f"   {name:<18} {text}")

    print(f"\n2. Throughput: samples/s, median of {repeats} interleaved repeats (spread min–max), "
          "and the median's µs per frame")
    rates = throughput(v, repeats, signal_seconds)
    med = {k: statistics.median(x) for k, x in rates.items()}
    frame_us = lambda name: FRAME / med[name] * 1e6
    labels = {
        "node": "fused node, Node.step per 20-sample frame",
        "kernel": "fused kernel called directly per frame",
        "session": "Session.run (node + tap copy per frame)",
        "hand": "hand-written numba loop, per frame",
        "numpy_lfilter": "numpy + scipy lfilter per section, loop in Python floats",
        "numpy_sosfilt": "numpy + scipy sosfilt per filter, loop in Python floats",
        "numpy_closed": "numpy + scipy, loop rewritten as closed-loop filter",
        "numpy_scipy_loop": "numpy + scipy, loop as 1-sample scipy calls",
        "kernel_one_call": "fused kernel, whole run in one call",
        "hand_one_call": "hand-written, whole run in one call",
    }
    for name, label in labels.items():
        print(f"   {label:<58} {med[name]:>13,.0f}  ({spread(rates[name])})  "
              f"{frame_us(name):8.2f} µs/frame")
    ratio = lambda a, b: statistics.median(x / y for x, y in zip(rates[a], rates[b]))

    print("   numpy/scipy (lfilter) baseline, per part, µs per frame:")
    for name, values in numpy_parts(v, repeats).items():
        print(f"     {name:<56} {statistics.median(values):8.2f}  ({spread(values)})")

    print(f"\n3. Python-side cost of one call, µs per call, median of {3 * repeats} interleaved "
          "repeats (spread)")
    costs = call_costs(model, repeats)
    cmed = {k: statistics.median(x) for k, x in costs.items()}
    for label, values in costs.items():
        print(f"   {label:<58} {cmed[label]:6.2f}  ({spread(values)})")

    st = None
    if not args.no_startup:
        warm_n, cold_n = (3, 0) if args.quick else (7, 3)
        print(f"\n4. Start-up of `rehabflow run` to the first sample, fresh processes "
              f"({warm_n} warm, {cold_n} cold, interleaved)")
        st = startup(warm_n, cold_n)
        for what, title in (("warm", "warm cache:  "), ("cold", "cold compile:")):
            if not st[what]:
                continue
            walls, cpus = [w for w, _ in st[what]], [c for _, c in st[what]]
            print(f"   {title} wall median {statistics.median(walls):5.2f} s (spread {spread(walls)} s); "
                  f"CPU median {statistics.median(cpus):5.2f} s (spread {spread(cpus)} s)")
        for key, title in (("breakdown_warm", "warm"), ("breakdown_cold", "cold")):
            b = st[key]
            if b is None:
                continue
            print(f"   breakdown, {title} cache (one process, kernel from cache: {b['cached']}): "
                  f"wall ms, CPU ms")
            for label, wall, cpu in b["steps"]:
                cpu_text = f"{cpu * 1e3:8.0f}" if cpu is not None else ""
                print(f"     {label:<64} {wall * 1e3:8.0f} {cpu_text}")
            print(f"     {'total':<64} {b['total'] * 1e3:8.0f} {b['total_cpu'] * 1e3:8.0f}")
        print("   python -X importtime of the run path: each package where first imported "
              "(cumulative ms; nested: numba includes llvmlite)")
        for name, seconds in st["imports"]:
            print(f"     {name:<62} {seconds * 1e3:8.0f} ms")

    print("\n5. Targets (issue 2)")
    # ratios: median over the repeats of the ratio within each repeat (side by side)
    r_hand = ratio("node", "hand")
    r_np = ratio("node", "numpy_lfilter")
    r_np_sos = ratio("node", "numpy_sosfilt")
    r_closed = ratio("node", "numpy_closed")
    rows = [
        ("fused node ≥ 50% of the hand-written loop (per frame)", f"{r_hand:.0%}",
         r_hand >= TARGETS["vs_hand"]),
        ("fused node ≥ 20× numpy/scipy (lfilter, Python-float loop)", f"{r_np:.1f}×",
         r_np >= TARGETS["vs_numpy"]),
        ("   same, against sosfilt per filter", f"{r_np_sos:.1f}×", r_np_sos >= TARGETS["vs_numpy"]),
        ("   same, against the closed-loop rewrite (not faithful)", f"{r_closed:.1f}×",
         r_closed >= TARGETS["vs_numpy"]),
        ("Python-side cost of a frame call < 5 µs (Node.step, n=0, 20 blocks)",
         f"{cmed['20-block graph: Node.step(k0, 0)']:.2f} µs",
         cmed["20-block graph: Node.step(k0, 0)"] < TARGETS["call_us"]),
        ("   Session.run per frame (one tap) < 5 µs",
         f"{cmed['trivial graph: Session.run per frame, one tap']:.2f} µs",
         cmed["trivial graph: Session.run per frame, one tap"] < TARGETS["call_us"]),
    ]
    if st:
        for what, label, target in (("warm", "start-up from the cache to the first sample < 1.5 s", "warm_s"),
                                    ("cold", "cold compile, start to the first sample < 10 s", "cold_s")):
            if not st[what]:
                continue
            wall = statistics.median(w for w, _ in st[what])
            cpu = statistics.median(c for _, c in st[what])
            rows.append((label + " (wall)", f"{wall:.2f} s", wall < TARGETS[target]))
            rows.append(("   same, CPU seconds of the process (what an idle machine would take)",
                         f"{cpu:.2f} s", cpu < TARGETS[target]))
    for label, value, ok in rows:
        print(f"   {label:<68} {value:>10}  {verdict(ok)}")
    print(f"   (extra: kernel called directly / hand-written, per frame {ratio('kernel', 'hand'):.0%}; "
          f"whole run in one call {ratio('kernel_one_call', 'hand_one_call'):.0%}; "
          f"hand-written / numpy lfilter baseline {ratio('hand', 'numpy_lfilter'):.1f}×)")
    print("   (ratios: median over the repeats of the ratio within a repeat; absolute figures on "
          f"a machine with load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
