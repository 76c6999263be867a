"""Closed-loop trial graphs used by the ILC tests and the benchmark: the nominal elbow of eq. 21
under P-type ILC, and the Hammerstein FES muscle driving the elbow under Newton ILC."""
import numpy as np

ELBOW = {"inertia": 0.02, "damping": 0.03, "stiffness": 0.01, "gravity_gain": 0.02}   # eq. 21
#: the P-type design for the nominal elbow: a lead of 1.1 s compensates the plant's phase lag
#: at the motion's frequencies, the 1 Hz zero-phase Q-filter removes what it cannot learn
P_DESIGN = {"gain": 0.025, "shift": 1100, "q_cutoff": 1.0}
FES_GAIN = 0.05                         # b of eq. 22: torque per unit of muscle output
MUSCLE = {"b": [0.0905777], "a": [-1.0117533, 0.0959906]}


def elbow_p_graph(plant=None, ilc=None, trials=10, frame=50):
    """sequencer → error → ilc_p → joint (tau_p: τ = B_p·u, eq. 22) → back to the error."""
    arm = {"type": "joint", "external_reset": "level", **ELBOW, **(plant or {})}
    return {"graph": "elbow_p_ilc", "rate": 1000, "frame": frame, "duration": 10.0 * trials,
            "blocks": {
                "seq": {"type": "trial_sequencer"},
                "err": {"type": "sum", "signs": "+-"},
                "ilc": {"type": "ilc_p", **P_DESIGN, **(ilc or {})},
                "zero": {"type": "constant", "value": 0.0},
                "arm": arm,
                "metrics": {"type": "trial_metrics", "inputs": 1, "max_trials": trials},
                "end": {"type": "stop_simulation"}},
            "wires": ["seq.elbow -> err.in1", "arm.angle -> err.in2", "err -> ilc -> arm.tau_p",
                      "zero -> arm.tau_fes", "seq.reset -> arm.reset", "err -> metrics.in1",
                      "metrics.end -> end"]}


def fes_newton_graph(plant=None, muscle=None, ilc=None, trials=6, frame=50):
    """sequencer → error → (20 Hz) ilc_newton → fes_muscle → (1 kHz) joint → back to the error.

    The muscle pulls the elbow up to 45° and holds it (a one-way actuator cannot be made to
    follow a return faster than the joint falls back by itself), then the trial ends."""
    arm = {"type": "joint", "external_reset": "level", "b_p": FES_GAIN, **ELBOW, **(plant or {})}
    return {"graph": "fes_newton_ilc", "rate": 1000, "frame": frame, "duration": 10.0 * trials,
            "blocks": {
                "seq": {"type": "trial_sequencer", "phase_times": [1.0, 4.0, 9.96, 10.0]},
                "err": {"type": "sum", "signs": "+-"},
                "sample": {"type": "rate_transition", "rate": 20},
                "ilc": {"type": "ilc_newton", "model_gain": FES_GAIN, **(ilc or {})},
                "muscle": {"type": "fes_muscle", "external_reset": "level", **MUSCLE, **(muscle or {})},
                "hold": {"type": "rate_transition", "rate": 1000},
                "zero": {"type": "constant", "value": 0.0},
                "arm": arm,
                "metrics": {"type": "trial_metrics", "inputs": 1, "max_trials": trials},
                "end": {"type": "stop_simulation"}},
            "wires": ["seq.elbow -> err.in1", "arm.angle -> err.in2", "err -> sample -> ilc -> muscle.in",
                      "muscle.out -> hold -> arm.tau_p", "zero -> arm.tau_fes", "seq.reset -> arm.reset",
                      "seq.reset -> muscle.reset", "err -> metrics.in1", "metrics.end -> end"]}


def per_trial(signals, port="rms"):
    """The metric of every finished trial (degrees), from a run's trial_metrics outputs."""
    done = signals["metrics.done"]
    return np.atleast_2d(signals[f"metrics.{port}"][done].T).T[:, 0]


def first_below_2_degrees(rms):
    """The (1-based) trial whose RMS error first falls below 2°, or None."""
    below = np.asarray(rms) < 2.0
    return int(np.argmax(below)) + 1 if below.any() else None


def slower_muscle(scale):
    """The muscle's dominant time constant scaled by `scale` (its pole p → p^(1/scale)), the
    DC gain kept."""
    p1, p2 = np.sort(np.abs(np.roots([1.0, *MUSCLE["a"]])))[::-1]
    q1 = p1 ** (1.0 / scale)
    b0 = MUSCLE["b"][0] * (1 - q1) / (1 - p1)
    return {"a": [-(q1 + p2), q1 * p2], "b": [b0]}
