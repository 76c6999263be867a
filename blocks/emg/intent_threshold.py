import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled


class IntentThreshold(Block):
    """Grasp / release intent from α, with hysteresis and a minimum dwell time (paper section 5).

    release → grasp   when α(k) > level + h/2   and the state has lasted ≥ dwell
    grasp → release   when α(k) < level − h/2   and the state has lasted ≥ dwell
    With h = 0 and dwell = 0 this is the paper's rule: α > 0.3 grasp, α < 0.3 release. The
    hysteresis band h and the dwell time keep noise on α from chattering the hand. The state
    starts in release, with the dwell already satisfied. A NaN α changes nothing.
    Outputs: the state (true = grasp) and one-sample events at each transition.
    """

    type = "intent_threshold"
    domain = "emg"
    params = (Param("level", "float", default=0.3, range="[0, 1]", doc="threshold on α (paper: 0.3)"),
              Param("hysteresis", "float", default=0.05, range="[0, 1]",
                    doc="h: width of the band around level where the state is kept"),
              Param("dwell", "float", default=0.2, unit="s", range="[0, inf)",
                    doc="minimum time in a state before the next transition"))
    inputs = (In("in", width=1, doc="α, intent coefficient"),)
    outputs = (Out("state", width=1, dtype="bool", doc="true = grasp, false = release"),
               Out("grasp_onset", width=1, dtype="bool", doc="true at the sample the grasp starts"),
               Out("release_onset", width=1, dtype="bool", doc="true at the sample the release starts"))
    sample_time = "inherited (the α rate)"

    def check(self, ctx):
        lo, hi = self.p.level - self.p.hysteresis / 2, self.p.level + self.p.hysteresis / 2
        if lo < 0.0 or hi > 1.0:
            raise ParamError("hysteresis", f"the band [{lo:g}, {hi:g}] around level {self.p.level:g} "
                             "leaves [0, 1], where α lives", f"hysteresis ≤ {2 * min(self.p.level, 1 - self.p.level):g}")

    def data(self, ctx):
        return {"on": self.p.level + self.p.hysteresis / 2, "off": self.p.level - self.p.hysteresis / 2,
                "dwell": int(round(self.p.dwell * ctx.fs))}

    def state(self, ctx):
        """grasp: the current state; since: samples since the last transition (saturating)."""
        dwell = int(round(self.p.dwell * ctx.fs))
        return {"grasp": np.zeros(1, np.bool_), "since": np.full(1, dwell, np.int64)}

    @compiled
    def step(on, off, dwell, grasp, since, u, state, grasp_onset, release_onset):
        a, was, lasted = u[0], grasp[0], since[0]     # read the state once, then decide
        settled = lasted >= dwell
        rise = settled and not was and a > on
        fall = settled and was and a < off
        now = rise or (was and not fall)
        if rise or fall:
            lasted = 1
        elif lasted < dwell:
            lasted += 1
        grasp[0] = now
        since[0] = lasted
        state[0] = now
        grasp_onset[0] = rise
        release_onset[0] = fall
