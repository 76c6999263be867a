"""The state file of a scan: every trial so far and what the world must carry over, written
after each trial, so that an interrupted scan (Ctrl-C, a lost glove, a crash) resumes where it
stopped instead of stimulating the patient again.

It is JSON: {"format": 1, "scan": {profile, posture, seed, search, envelope, labels, kind},
"trials": [{pads, current, angles, error, rms}, …], "world": {…}}. A state file resumes only the
scan it was written by (the same profile, posture, seed, search, envelope and array, and the
same kind of world: simulated or live); it is written to a temporary file and renamed, so it is
whole whenever it exists.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..errors import Loc, UserError
from .trials import Candidate, Measurement, Trial

FORMAT = 1


def describe_scan(profile, posture: str, seed: int, search: str, envelope: dict, labels,
                  kind: str = "simulated") -> dict:
    """What identifies a scan: a state file resumes only a scan with the same description."""
    return {"profile": str(Path(profile).resolve()), "posture": posture, "seed": int(seed),
            "search": search, "envelope": envelope, "labels": list(labels), "kind": kind}


def load_state(path: Path, scan: dict) -> tuple[list, dict]:
    """(trials, world) from a state file of this scan; UserError for one of another scan or a
    file that is not a state file."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        if data.get("format") != FORMAT:
            raise ValueError(f"format {data.get('format')!r}, expected {FORMAT}")
        trials = [Trial(i + 1, Candidate(tuple(t["pads"]), float(t["current"])),
                        Measurement(np.asarray(t["angles"], dtype=np.float64),
                                    np.asarray(t["error"], dtype=np.float64), float(t["rms"])))
                  for i, t in enumerate(data["trials"])]
        written = data["scan"]
        world = dict(data.get("world") or {})
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UserError(f"{path} is not a scan state file ({exc})", loc=Loc(str(path)),
                        hint="remove it, or start again with --restart") from None
    differs = [key for key in scan if written.get(key) != scan[key]]
    if differs:
        shown = ", ".join(f"{key}: {written.get(key)!r} there, {scan[key]!r} now" for key in differs)
        raise UserError(f"{path} is the state of another scan ({shown})", loc=Loc(str(path)),
                        hint="resume it with the same settings, or start again with --restart")
    return trials, world


def save_state(path: Path, scan: dict, trials, world: dict) -> None:
    """Write the state whole: to a temporary file, then renamed over the old one."""
    path = Path(path)
    data = {"format": FORMAT, "scan": scan, "world": world,
            "trials": [{"pads": list(t.candidate.pads), "current": t.candidate.current,
                        "angles": t.measurement.angles.tolist(), "error": t.measurement.error.tolist(),
                        "rms": t.measurement.rms} for t in trials]}
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, path)
