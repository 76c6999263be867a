"""glove_calibration: a data glove's raw flexion sensors turned into finger joint angles (°)."""
import numpy as np

from blocks.control.posture_rms import JOINTS
from pipeline.block import Block, In, Out, Param, ParamError, compiled

#: the fist's joint angles assumed when the profile gives none: [MCP, PIP] (°), a full fist
FIST = (90.0, 100.0)


def joint_values(value, param: str) -> np.ndarray:
    """8 values in posture_rms's order from [MCP, PIP] (the same for every finger) or 8 values."""
    values = np.asarray(value, dtype=np.float64)
    if values.size == 2:
        return np.tile(values, 4)
    if values.size == len(JOINTS):
        return values.copy()
    raise ParamError(param, f"{values.size} values", "[MCP, PIP] for every finger, or 8 values ("
                     + ", ".join(JOINTS) + ")")


class GloveCalibration(Block):
    """Data glove calibration: each flexion sensor's raw reading mapped linearly to its joint angle (two postures).

    φ_q(k) = φ_flat,q + g_q · (r_q(k) − r_flat,q),   g_q = (φ_fist,q − φ_flat,q) / (r_fist,q − r_flat,q)
    r_q: the raw reading of the sensor over joint q (MCP and PIP of index, middle, ring, little
    finger: posture_rms's order, the glove's channels picked in that order), r_flat,q and
    r_fist,q its readings with the hand held flat (every joint at φ_flat: 0° on a table) and
    closed in a fist (φ_fist: by default MCP 90°, PIP 100°, or as measured with a goniometer).
    The gain g_q and offset φ_flat − g·r_flat are those of a CyberGlove's or 5DT's own linear
    calibration; two postures that span each joint's range determine both, per sensor. A bend
    sensor is nearly linear over that range; its cross-talk from neighbouring joints and from
    abduction is not modelled. Readings beyond the two postures extrapolate (nothing is clipped:
    a hand that opens further than flat reads negative). A NaN reading gives a NaN angle.
    No state; direct feedthrough.
    """

    type = "glove_calibration"
    domain = "io"
    params = (
        Param("flat", "vector", doc="each sensor's raw reading with the hand flat (8 values, in the order of `in`)"),
        Param("fist", "vector", doc="each sensor's raw reading with the hand closed in a fist (8 values)"),
        Param("flat_angles", "vector", default=(0.0, 0.0), unit="°",
              doc="the flat hand's joint angles: [MCP, PIP] for every finger, or 8 values"),
        Param("fist_angles", "vector", default=FIST, unit="°",
              doc="the fist's joint angles: [MCP, PIP] for every finger, or 8 values"),
    )
    inputs = (In("in", width=8, doc="raw readings of the sensors over " + ", ".join(JOINTS)),)
    outputs = (Out("angles", width=8, doc="MCP, PIP of index, middle, ring, little finger", unit="°"),)

    def calibration(self) -> tuple[np.ndarray, np.ndarray]:
        """(gain, offset) per joint: φ = offset + gain · r."""
        flat = self._readings("flat")
        fist = self._readings("fist")
        flat_angles = joint_values(self.p.flat_angles, "flat_angles")
        fist_angles = joint_values(self.p.fist_angles, "fist_angles")
        same = [JOINTS[q] for q in range(len(JOINTS)) if flat[q] == fist[q]]
        if same:
            raise ParamError("fist", f"the {same[0]} sensor reads {fist[JOINTS.index(same[0])]:g} flat and "
                             "in a fist: it does not measure that joint",
                             "readings that differ between the two postures (is the glove's channel "
                             "order the one selected?)")
        if np.any(fist_angles == flat_angles):
            raise ParamError("fist_angles", "a joint has the same angle flat and in a fist",
                             "fist angles that differ from the flat hand's, e.g. [90, 100]")
        gain = (fist_angles - flat_angles) / (fist - flat)
        return gain, flat_angles - gain * flat

    def _readings(self, param: str) -> np.ndarray:
        values = np.asarray(getattr(self.p, param), dtype=np.float64)
        if values.size != len(JOINTS):
            raise ParamError(param, f"{values.size} readings", f"{len(JOINTS)} raw readings, one per sensor ("
                             + ", ".join(JOINTS) + ")")
        return values

    def check(self, ctx):
        self.calibration()

    def data(self, ctx):
        gain, offset = self.calibration()
        return {"gain": gain, "offset": offset}

    @compiled
    def step(gain, offset, u, angles):
        for q in range(angles.size):
            angles[q] = offset[q] + gain[q] * u[q]
