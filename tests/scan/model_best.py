"""The best solution of a simulated subject's hand model, found offline (no noise, no fatigue):
every candidate where that is feasible (a 16-pad array: about 900,000 pad sets × amplitudes),
and a long multi-start hill climb over the whole space otherwise (a 32-pad array has hundreds of
millions of sets). Also how a scan's choice ranks among all candidates. Used by tests/scan."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from blocks.control.posture_rms import POSTURES
from blocks.plant.hand_model import ANATOMY, hand_anatomy, static_posture
from pipeline.scan.search import one_pad_away


class HandModel:
    """The noise-free, rested hand of a SimulatedTrials world, scored by eq. 15 for its posture."""

    def __init__(self, trials):
        anatomy = hand_anatomy(trials.model.blocks["hand.model"].inst.p)
        self.arrays = tuple(anatomy[k] for k in ANATOMY)
        self.muscles = len(anatomy["spread"])
        self.flexor = trials.posture == "grasp"          # which array the scan stimulates
        self.pads = len(trials.labels)
        self.other = len(anatomy["extensor_positions"] if self.flexor else anatomy["flexor_positions"])
        self.desired = np.tile(np.asarray(POSTURES[trials.posture], dtype=np.float64), 4)
        self.labels = trials.labels

    def rms(self, pads, current) -> float:
        """Eq. 15 of the posture this pad set (indices) at this amplitude holds."""
        currents = np.zeros(self.pads)
        currents[list(pads)] = current / len(pads)
        return float(_rms_many(*self.arrays, self.flexor, self.other, self.muscles, self.desired,
                               currents[None, :], np.ones(1))[0, 0])

    def all_rms(self, masks: np.ndarray, amplitudes) -> np.ndarray:
        """sets × amplitudes: eq. 15 of every set (rows of 0/1 over the pads) at every amplitude."""
        shares = masks / masks.sum(axis=1)[:, None]
        return _rms_many(*self.arrays, self.flexor, self.other, self.muscles, self.desired, shares,
                         np.asarray(amplitudes, dtype=np.float64))


@njit(cache=True)
def _rms_many(motor, spread, gain, threshold, span, array, torque, rest, stiffness, lo, hi,
              flexor_positions, extensor_positions, flexor_first, other, muscles, desired, shares, amplitudes):
    out = np.zeros((shares.shape[0], amplitudes.size))
    idle, fatigue, activation, posture = np.zeros(other), np.zeros(muscles), np.zeros(muscles), np.zeros(8)
    currents = np.zeros(shares.shape[1])
    for s in range(shares.shape[0]):
        for a in range(amplitudes.size):
            for p in range(currents.size):
                currents[p] = shares[s, p] * amplitudes[a]
            if flexor_first:
                static_posture(motor, spread, gain, threshold, span, array, torque, rest, stiffness, lo, hi,
                               flexor_positions, extensor_positions, currents, idle, fatigue, activation, posture)
            else:
                static_posture(motor, spread, gain, threshold, span, array, torque, rest, stiffness, lo, hi,
                               flexor_positions, extensor_positions, idle, currents, fatigue, activation, posture)
            acc = 0.0
            for q in range(8):
                acc += (desired[q] - posture[q]) ** 2
            out[s, a] = math.sqrt(acc / 8.0)
    return out


def every_set(pads: int, fewest: int, most: int) -> np.ndarray:
    """Every set of fewest … most of `pads` pads, as rows of 0/1 (pads ≤ 20)."""
    bits = (np.arange(1 << pads)[:, None] >> np.arange(pads)) & 1
    size = bits.sum(axis=1)
    return bits[(size >= fewest) & (size <= most)].astype(np.float64)


def exhaustive(model: HandModel, space):
    """(best rms, its pads, its amplitude, the rms of every candidate) over the whole space."""
    masks = every_set(len(space.labels), *space.sizes)
    rms = model.all_rms(masks, space.amplitudes)
    row, column = np.unravel_index(int(np.argmin(rms)), rms.shape)
    return float(rms[row, column]), tuple(np.flatnonzero(masks[row])), space.amplitudes[column], rms


def global_search(model: HandModel, space, starts: int = 24, seed: int = 0):
    """(best rms, pads, amplitude) of a multi-start hill climb on the model: from each random
    start, the best of every set one pad away (added, removed, swapped) at every amplitude, until
    none is better."""
    rng = np.random.default_rng(seed)
    fewest, most = space.sizes
    pads_all = list(range(len(space.labels)))
    best = (math.inf, None, None)
    for _ in range(starts):
        n = int(rng.integers(fewest, most + 1))
        current = tuple(sorted(int(p) for p in rng.choice(pads_all, n, replace=False)))
        value = math.inf
        while True:
            moves = one_pad_away(current, pads_all, fewest, most)
            masks = np.zeros((len(moves), len(pads_all)))
            for row, move in enumerate(moves):
                masks[row, list(move)] = 1.0
            rms = model.all_rms(masks, space.amplitudes)
            row, column = np.unravel_index(int(np.argmin(rms)), rms.shape)
            if rms[row, column] >= value:
                break
            value, current, amplitude = float(rms[row, column]), moves[row], space.amplitudes[column]
        if value < best[0]:
            best = (value, current, amplitude)
    return best

