"""Where each signal goes in a rerun recording: its entity paths, and the timelines.

A signal `block.port` is the entity `/block/port` (a subsystem's `emg.env.out` is
`/emg/env/out`), on the timeline `t`: the sample clock, in seconds. Its onsets (events) are
`/events/block/port`, its values as text `/text/block/port`, its trials overlaid
`/per_trial/block/port/trial_NNN` on the timeline `trial_time` (seconds since the trial began);
a panel's threshold line is `/thresholds/<panel>`.
"""
from __future__ import annotations

import re

TIMELINE = "t"                 # the sample clock, s
TRIAL_TIMELINE = "trial_time"  # time since the trial began, s


def entity(signal: str) -> str:
    return "/" + signal.replace(".", "/")


def event_entity(signal: str) -> str:
    return "/events" + entity(signal)


def text_entity(signal: str) -> str:
    return "/text" + entity(signal)


def trial_root(signal: str) -> str:
    return "/per_trial" + entity(signal)


def trial_entity(signal: str, trial: int) -> str:
    return f"{trial_root(signal)}/trial_{trial:03d}"


def threshold_entity(panel_title: str) -> str:
    return "/thresholds/" + (re.sub(r"[^A-Za-z0-9_]+", "_", panel_title).strip("_") or "panel")
