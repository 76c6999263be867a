import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled


class IntentThreshold(Block):
    """Grasp / release intent from α: hysteresis sized to α's own noise, and a dwell (section 5).

    release → grasp   when α(k) > on    and the state has lasted ≥ dwell
    grasp → release   when α(k) < off   and the state has lasted ≥ dwell
        on  = level + h/2
        off = level − max(h/2, z·σ),    σ = ν·level
    With h = 0, ν = 0 and dwell = 0 this is the paper's rule: α > 0.3 grasp, α < 0.3 release.

    Why the noise band: the EMG is a random signal whose amplitude is the effort, so the noise
    of its envelope, and of α, grows with the effort. ν is α's noise in maximum contraction (the
    sd of α at α = 1, measured at calibration: rehabflow calibrate --noise writes it into the
    subject profile as emg_noise), and σ = ν·level is α's noise at the level. On a slow force
    ramp α stays near the level for seconds, and each time its noise crosses a band narrower
    than itself the hand grasps or releases once more. So the release edge sits z noise sd's
    below the level: once the hand has closed, a dip of the noise does not open it, a clear drop
    of the effort does; after a release, a new grasp needs α to climb the whole band back, which
    the (smaller) noise at the lower level does not do. The grasp edge stays at the paper's level,
    its latency unchanged. z = 3.5 gives one grasp and one release per contraction on real
    surface EMG, recorded and in 5–10 s trapezoid ramps (README, "Intent on real EMG"); the cost
    is a later release, at α < level·(1 − z·ν): α < 0.06 for real EMG's ν ≈ 0.23 (8 Hz
    envelope), α < 0.2 for the synthetic subjects' ν ≈ 0.1.
    The fixed band h and the dwell keep the fast noise of α from turning a transition straight
    back. The state starts in release at sample 0 and, like any state, lasts at least `dwell`:
    what the chain outputs while it starts (the comb's first N_s samples have no history yet,
    the envelope rises) cannot grasp. A NaN α changes nothing.
    Outputs: the state (true = grasp) and one-sample events at each transition.
    """

    type = "intent_threshold"
    domain = "emg"
    params = (Param("level", "float", tunable=True, default=0.3, range="[0, 1]", doc="threshold on α (paper: 0.3)"),
              Param("hysteresis", "float", tunable=True, default=0.05, range="[0, 1]",
                    doc="h: width of the band around level where the state is kept"),
              Param("dwell", "float", tunable=True, default=0.2, unit="s", range="[0, inf)",
                    doc="minimum time in a state (the first one too) before the next transition"),
              Param("noise", "float", tunable=True, default=0.0, range="[0, 1)",
                    doc="ν: α's noise in maximum contraction, the sd of α at α = 1 (a fraction of "
                        "α's range; the profile's emg_noise, from rehabflow calibrate --noise); 0: "
                        "no noise band"),
              Param("noise_band", "float", tunable=True, default=3.5, range="[0, inf)",
                    doc="z: the release edge sits z·ν·level below level (in sd's of α's noise there)"))
    inputs = (In("in", width=1, doc="α, intent coefficient"),)
    outputs = (Out("state", width=1, dtype="bool", doc="true = grasp, false = release"),
               Out("grasp_onset", width=1, dtype="bool", doc="true at the sample the grasp starts"),
               Out("release_onset", width=1, dtype="bool", doc="true at the sample the release starts"))
    sample_time = "inherited (the α rate)"

    def _edges(self) -> tuple[float, float]:
        """(on, off): the grasp and release edges."""
        p = self.p
        return p.level + p.hysteresis / 2, p.level - max(p.hysteresis / 2, p.noise_band * p.noise * p.level)

    def check(self, ctx):
        lo, hi = self.p.level - self.p.hysteresis / 2, self.p.level + self.p.hysteresis / 2
        if lo < 0.0 or hi > 1.0:
            raise ParamError("hysteresis", f"the band [{lo:g}, {hi:g}] around level {self.p.level:g} "
                             "leaves [0, 1], where α lives", f"hysteresis ≤ {2 * min(self.p.level, 1 - self.p.level):g}")
        off = self._edges()[1]
        if off <= 0.0:
            raise ParamError("noise", f"the release edge level·(1 − noise_band·noise) = {off:g} (level "
                             f"{self.p.level:g}, noise_band {self.p.noise_band:g}, noise {self.p.noise:g}) "
                             "is not above 0: α could never fall below it",
                             f"noise < {1 / self.p.noise_band:g} for noise_band {self.p.noise_band:g}, "
                             "or a smaller noise_band")

    def data(self, ctx):
        on, off = self._edges()
        return {"on": on, "off": off, "dwell": int(round(self.p.dwell * ctx.fs))}

    def state(self, ctx):
        """grasp: the current state; since: samples since the last transition (saturating at
        dwell), 0 at the start: the first state lasts `dwell` too."""
        return {"grasp": np.zeros(1, np.bool_), "since": np.zeros(1, np.int64)}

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
