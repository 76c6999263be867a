import math

import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled

#: the finger joints a posture lists, in this order (a data glove's, finger by finger)
JOINTS = ("index MCP", "index PIP", "middle MCP", "middle PIP", "ring MCP", "ring PIP",
          "little MCP", "little PIP")

#: the desired postures [MCP, PIP] of every finger, in degrees (flexion positive). The paper
#: (section 3.1) scores "the desired hand gesture" by eq. 15 without giving its angles; these
#: are a power grasp around a cylinder of about 5 cm and an open hand ready to grasp.
POSTURES = {"grasp": (55.0, 65.0), "release": (5.0, 8.0)}


def desired_posture(posture: str, desired=None) -> np.ndarray:
    """The 8 desired angles of a preset posture, or of `desired` ([MCP, PIP] or 8 values)."""
    if posture != "custom":
        return np.tile(np.asarray(POSTURES[posture], dtype=np.float64), 4)
    values = np.asarray(desired, dtype=np.float64)
    if values.size == 2:
        return np.tile(values, 4)
    if values.size == len(JOINTS):
        return values.copy()
    raise ParamError("desired", f"{values.size} angles", "[MCP, PIP] for every finger, or 8 angles "
                     "(" + ", ".join(JOINTS) + ")")


class PostureRms(Block):
    """Finger posture error against a desired posture (paper eq. 15).

    RMS = √( (1/8) · Σ_{k=1..4} [ (φ_dM,k − φ_M,k)² + (φ_dP,k − φ_P,k)² ] )
    φ_M,k, φ_P,k: the MCP and PIP angles of finger k (index, middle, ring, little), in degrees;
    φ_d the desired posture: the grasp (MCP 55°, PIP 65°) or release (MCP 5°, PIP 8°) preset for
    every finger (the paper gives one desired MCP and PIP angle), or custom angles. error is
    φ_d − φ per joint; within is RMS ≤ tolerance (the paper's target: ±3°). A NaN angle gives a
    NaN RMS, never `within`.
    """

    type = "posture_rms"
    domain = "control"
    params = (
        Param("posture", "choice", default="grasp", choices=("grasp", "release", "custom"),
              doc="the desired posture: the grasp or release preset, or `desired`"),
        Param("desired", "vector", default=(0.0, 0.0), unit="°",
              doc="custom posture: [MCP, PIP] for every finger, or the 8 angles in the order of `in`"),
        Param("tolerance", "float", tunable=True, default=3.0, unit="°", range="(0, inf)",
              doc="`within` when the RMS is at most this (paper: ±3°)"),
    )
    inputs = (In("in", width=8, doc="finger angles: " + ", ".join(JOINTS), unit="°"),)
    outputs = (Out("rms", width=1, doc="posture error RMS (eq. 15)", unit="°"),
               Out("error", width=8, doc="desired − measured, per joint", unit="°"),
               Out("within", width=1, dtype="bool", doc="RMS ≤ tolerance"))

    def check(self, ctx):
        desired_posture(self.p.posture, self.p.desired)

    def data(self, ctx):
        return {"desired": desired_posture(self.p.posture, self.p.desired), "tolerance": self.p.tolerance}

    @compiled
    def step(desired, tolerance, u, rms, error, within):
        acc = 0.0
        for q in range(desired.size):
            e = desired[q] - u[q]
            error[q] = e
            acc += e * e
        value = math.sqrt(acc / desired.size)              # eq. 15
        rms[0] = value
        within[0] = value <= tolerance
