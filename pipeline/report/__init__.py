"""`rehabflow report REC.mcap -o DIR`: the figures of a reach-to-grasp training session as PNG
and one HTML page that shows them with the session's provenance.

One job per module: `session` (the recording read per trial and joint), `figures` (the paper's
figures, matplotlib: the `report` extra), `page` (the HTML). `write_report` does all of it and
returns the figures and the arrays they plot (also saved, as report.npz).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import Loc, UserError
from ..recording import load
from . import figures
from .page import html_page
from .session import Session, read_session

DPI = 110


@dataclass
class Report:
    """What was written: the page, each figure (title -> (file, matplotlib Figure)), the arrays."""

    page: Path
    figures: dict
    arrays: dict
    session: Session


def write_report(recording, out, trials=None) -> Report:
    """The report of a recording in the folder `out`; trials: those whose angles are drawn
    (default: the first, the middle and the last)."""
    rec = load(recording)
    session = read_session(rec)
    if session.trials == 0:
        raise UserError(f"{recording} holds no whole trial ({rec.duration:.2f} s; a trial is "
                        f"{session.trial_seconds:g} s)", loc=Loc(str(recording)))
    chosen = _chosen(trials, session.trials)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    arrays: dict = {}
    made = {"tracking error per trial (Figure 16)": ("tracking_error.png", figures.tracking_error(session, arrays)),
            "RMS error per trial against the target (Figures 15–16)": ("rms_per_trial.png",
                                                                      figures.rms_per_trial(session, arrays)),
            "joint angle vs desired (Figure 15)": ("angles.png", figures.angles(session, chosen, arrays))}
    stimulation = figures.stimulation(session, arrays)
    if stimulation is not None:
        made["stimulation per channel with α and the grasp onsets (Figure 17)"] = ("stimulation.png", stimulation)
    for name, figure in made.values():
        figure.savefig(out / name, dpi=DPI)
    np.savez(out / "report.npz", **arrays)
    page = out / "index.html"
    page.write_text(html_page(session, {title: name for title, (name, _) in made.items()}, chosen), encoding="utf-8")
    return Report(page, {title: (out / name, figure) for title, (name, figure) in made.items()}, arrays, session)


def _chosen(trials, count: int) -> list[int]:
    if not trials:
        return sorted({1, (count + 1) // 2, count})
    bad = [t for t in trials if not 1 <= t <= count]
    if bad:
        raise UserError(f"--trials {bad[0]}: the session has trials 1 … {count}", loc=Loc("--trials"))
    return list(trials)


__all__ = ["Report", "write_report"]
