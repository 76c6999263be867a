"""A data glove on LSL for the live-scan tests, run inside their network namespace (tests/netns.py)
as `python -m tests.scan.glove_outlet --profile PROFILE --angles A1,…,A8`: a CyberGlove-like
stream (the profile's glove: name, channel count, the sensors over the 8 joints) whose readings
are those of a hand held at `angles` (°, posture_rms's order), made from the profile's two
calibration postures, the inverse of glove_calibration:

    r_q = r_flat,q + (φ_q − φ_flat,q) · (r_fist,q − r_flat,q) / (φ_fist,q − φ_flat,q)

with seeded noise of --noise raw units on every channel (the other channels read mid-range).
It pushes 5 samples every 50 ms at its nominal rate and prints "ready" once its outlet is up;
a test that stops the process (SIGSTOP) has a glove that stops answering, its connection kept.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import yaml

from blocks.io import lsl_config

CHUNK = 5


def readings(glove: dict, angles: np.ndarray) -> np.ndarray:
    """The raw readings of all the stream's channels for a hand held at `angles`."""
    flat, fist = np.asarray(glove["flat"], float), np.asarray(glove["fist"], float)
    flat_angles = np.resize(np.asarray(glove["flat_angles"], float), 8)
    fist_angles = np.resize(np.asarray(glove["fist_angles"], float), 8)
    raw = np.full(int(glove["channels"]), 128.0)
    sensors = [int(s) - 1 for s in glove["sensors"]]
    raw[sensors] = flat + (angles - flat_angles) * (fist - flat) / (fist_angles - flat_angles)
    return raw


def main() -> None:
    parser = argparse.ArgumentParser(prog="glove_outlet")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--angles", required=True, help="8 joint angles, comma-separated (°)")
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--noise", type=float, default=0.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    with open(args.profile, encoding="utf-8") as file:
        glove = yaml.safe_load(file)["glove"]
    raw = readings(glove, np.asarray([float(a) for a in args.angles.split(",")]))
    pylsl = lsl_config.pylsl(glove["session"], "test glove")
    info = pylsl.StreamInfo(glove["name"], glove["stream_type"] or "MoCap", len(raw), args.rate, "float32", "glove-1")
    outlet = pylsl.StreamOutlet(info)
    print("ready", flush=True)
    rng = np.random.default_rng(args.seed)
    start, period = time.monotonic(), CHUNK / args.rate
    for i in range(10 ** 9):
        delay = start + i * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        outlet.push_chunk((raw + args.noise * rng.standard_normal((CHUNK, len(raw)))).astype(np.float32))


if __name__ == "__main__":
    main()
