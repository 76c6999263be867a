import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled


class EmgNormalize(Block):
    """Intent coefficient α from the EMG envelope (paper eq. 17), clipped to [0, 1].

    α(k) = (EMG_f(k) − EMG_0) / (EMG_Max − EMG_0),   then clipped to [0, 1]
    EMG_f is the envelope now, EMG_0 the envelope at rest and EMG_Max the envelope in isometric
    maximum contraction (both from `rehabflow calibrate`). 0 = no intent, 1 = maximum active
    effort. A NaN envelope gives a NaN α (downstream blocks count it and refuse to act on it).
    """

    type = "emg_normalize"
    domain = "emg"
    params = (Param("rest", "vector", tunable=True, unit="V",
                    doc="EMG_0: the envelope at rest (one per element, or one for all)"),
              Param("max", "vector", tunable=True, unit="V", doc="EMG_Max: the envelope in maximum contraction"))
    inputs = (In("in", doc="EMG envelope EMG_f", unit="V"),)
    outputs = (Out("out", doc="α, intent coefficient in [0, 1]"),)
    sample_time = "inherited"

    def _widths_of(self):
        return len(self.p.rest), len(self.p.max)

    def output_widths(self, in_widths):
        w = in_widths["in"]
        n = max(self._widths_of())
        return {"out": None if w is None else max(w, n)}

    def check_widths(self, in_widths):
        w, n = in_widths["in"], max(self._widths_of())
        if n > 1 and w not in (1, n):
            return [("in", f"width {w} does not fit rest/max of {n} entries", f"width 1 or {n}")]
        return []

    def check(self, ctx):
        rest, top = self.p.rest, self.p.max
        if len(rest) > 1 and len(top) > 1 and len(rest) != len(top):
            raise ParamError("max", f"{len(top)} entries do not match the {len(rest)} of rest",
                             f"{len(rest)} entries, or one")
        r, m = np.broadcast_arrays(rest, top)
        bad = np.flatnonzero(m <= r)
        if bad.size:
            i = int(bad[0])
            raise ParamError("max", f"EMG_Max = {m[i]:g} V is not above EMG_0 = {r[i]:g} V"
                             + (f" (element {i})" if r.size > 1 else "") + ": α would be undefined",
                             f"max > rest = {r[i]:g} V (calibrate: rehabflow calibrate GRAPH --subject PROFILE)")

    def data(self, ctx):
        w = ctx.out_widths["out"]
        return {"rest": np.broadcast_to(self.p.rest, (w,)).copy(),
                "top": np.broadcast_to(self.p.max, (w,)).copy()}

    @compiled
    def step(rest, top, u, y):
        one = u.size == 1
        for j in range(y.size):
            a = ((u[0] if one else u[j]) - rest[j]) / (top[j] - rest[j])     # eq. 17
            if a < 0.0:
                a = 0.0
            elif a > 1.0:
                a = 1.0
            y[j] = a                                                # NaN stays NaN
