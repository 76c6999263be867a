"""The paper's figures of a training session, drawn with matplotlib (the `report` extra):

- tracking error per trial, per joint (Figure 16): θ_d − θ over the time since each trial began;
- RMS error per trial against the target (Figures 15–16): one point per trial and joint, the
  2° target as a line;
- joint angle vs desired for chosen trials (Figure 15);
- stimulation per channel with α and the grasp onsets (Figure 17).

Each function returns a matplotlib Figure (no pyplot: no global state, no display); `arrays`
beside it holds exactly what was plotted, saved with the PNGs.
"""
from __future__ import annotations

import numpy as np

from ..errors import UserError
from .session import Session


def _figure(rows: int, width: float = 10.0, height: float = 3.0):
    try:
        from matplotlib.figure import Figure   # here: the report extra, only the report needs it
    except ImportError:
        raise UserError("rehabflow report needs matplotlib", hint="pip install 'rehabflow[report]'") from None
    figure = Figure(figsize=(width, height * rows), layout="constrained")
    axes = figure.subplots(rows, 1, squeeze=False)[:, 0]
    return figure, axes


def tracking_error(session: Session, arrays: dict):
    figure, axes = _figure(len(session.joints))
    for ax, joint in zip(axes, session.joints):
        for trial in range(1, session.trials + 1):
            t, error = joint.error(trial)
            ax.plot(t, error, linewidth=0.9, label=f"trial {trial}")
            arrays[f"error/{joint.label}/trial_{trial}"] = error
        arrays["error/t"] = t
        ax.axhline(0.0, color="0.6", linewidth=0.6)
        ax.set_title(f"{joint.label}: tracking error per trial")
        ax.set_xlabel("time in the trial [s]")
        ax.set_ylabel("θ_d − θ [°]")
        ax.legend(fontsize=7, ncol=5)
    return figure


def rms_per_trial(session: Session, arrays: dict):
    figure, axes = _figure(1, height=3.2)
    ax = axes[0]
    trials = np.arange(1, session.trials + 1)
    for joint in session.joints:
        rms = joint.rms()
        ax.plot(trials, rms, marker="o", label=joint.label)
        arrays[f"rms/{joint.label}"] = rms
    ax.axhline(session.target, color="tab:red", linestyle="--", label=f"target {session.target:g}°")
    arrays["rms/target"] = np.float64(session.target)
    ax.set_xticks(trials)
    ax.set_title("RMS tracking error per trial")
    ax.set_xlabel("trial")
    ax.set_ylabel("RMS error [°]")
    ax.legend()
    return figure


def angles(session: Session, chosen: list[int], arrays: dict):
    figure, axes = _figure(len(session.joints))
    for ax, joint in zip(axes, session.joints):
        for trial in chosen:
            t, angle, desired = joint.trials[trial - 1]
            ax.plot(t, angle, linewidth=1.0, label=f"θ, trial {trial}")
            arrays[f"angle/{joint.label}/trial_{trial}"] = angle
        ax.plot(t, desired, color="black", linestyle="--", linewidth=1.0, label="θ_d")
        arrays[f"desired/{joint.label}"] = desired
        ax.set_title(f"{joint.label}: angle vs desired")
        ax.set_xlabel("time in the trial [s]")
        ax.set_ylabel("angle [°]")
        ax.legend(fontsize=8)
    return figure


def stimulation(session: Session, arrays: dict):
    """None if the recording has no stimulation (the hand's chain was not recorded)."""
    if session.current is None:
        return None
    rec = session.rec
    current = rec[session.current]
    channels = current.data.reshape(len(current.data), -1)
    names = ["FPL (grasp)", "EDC (release)"] if channels.shape[1] == 2 else [f"channel {j}" for j in range(channels.shape[1])]
    rows = channels.shape[1] + 1
    figure, axes = _figure(rows, height=2.2)
    onsets = np.zeros(0)
    if session.onsets is not None:
        flag = np.asarray(rec[session.onsets].data, bool).reshape(-1)
        onsets = np.flatnonzero(flag & ~np.concatenate([[False], flag[:-1]])) / rec[session.onsets].rate
    arrays["stimulation/t"] = current.t
    for j, ax in enumerate(axes[:-1]):
        ax.step(current.t, channels[:, j], where="post", linewidth=1.0)
        arrays[f"stimulation/{j}"] = channels[:, j]
        ax.set_ylabel(f"{names[j]} [mA]")
        ax.set_title(f"stimulation: {names[j]}")
    ax = axes[-1]
    if session.alpha is not None:
        alpha = rec[session.alpha]
        ax.plot(alpha.t, alpha.data, linewidth=0.8, label="α")
        arrays["alpha/t"], arrays["alpha"] = alpha.t, np.asarray(alpha.data, np.float64)
    for ax_ in axes:
        for k, at in enumerate(onsets):
            ax_.axvline(at, color="tab:green", linewidth=0.8, label="grasp onset" if k == 0 and ax_ is ax else None)
    arrays["grasp_onsets"] = onsets
    ax.set_ylabel("α")
    ax.set_xlabel("time [s]")
    ax.set_title("intent coefficient α and the grasp onsets")
    ax.legend(fontsize=8)
    return figure
