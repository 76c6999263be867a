from pipeline.block import Block, In, Out, Param, compiled


class AntagonistSplit(Block):
    """Splits the error between the two antagonistic actuators of a joint (eq. 20).

    clamped (default): e_FES = max(e, 0),  e_p = max(−e, 0)   (each actuator only pulls)
    signed (eq. 20 as printed, [θ_p; θ_FES] = [−1; +1]·e):  e_FES = e,  e_p = −e
    e = θ_d − θ. In signed mode both learn from every error, in opposite senses; their ILCs'
    lower limit (0) keeps each input a pull.
    positive_to says which actuator a positive error calls for. Eq. 20 sends it to FES, which
    presumes θ measured in the FES's pulling direction; eq. 1 (and the `joint` block) measures θ
    in the PAM's (τ_p − τ_FES), and there a positive error calls for the PAM: a graph built on
    `joint` sets positive_to: pam (then e_p = max(e, 0), e_FES = max(−e, 0)).
    """

    type = "antagonist_split"
    domain = "control"
    params = (Param("positive_to", "choice", default="fes", choices=("fes", "pam"),
                    doc="the actuator a positive error goes to (eq. 20: fes)"),
              Param("mode", "choice", default="clamped", choices=("clamped", "signed"),
                    doc="clamped: each gets only the error it can act on; signed: eq. 20 as printed"))
    inputs = (In("in", doc="error e = θ_d − θ"),)
    outputs = (Out("fes", doc="error for the FES channel"), Out("pam", doc="error for the PAM channel"))

    def data(self, ctx):
        return {"to_fes": self.p.positive_to == "fes", "clamp": self.p.mode == "clamped"}

    @compiled
    def step(to_fes, clamp, u, fes, pam):
        for j in range(fes.size):
            e = u[j % u.size]
            pos, neg = e, -e
            if clamp:
                pos, neg = max(e, 0.0), max(-e, 0.0)
            if to_fes:
                fes[j], pam[j] = pos, neg
            else:
                pam[j], fes[j] = pos, neg
