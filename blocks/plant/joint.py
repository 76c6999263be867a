import math

import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled, compiled_helper

#: eq. 2: the diagonal damping and stiffness of the 5 DOF of RUPERT, in the order shoulder
#: flexion/extension, humeral rotation, elbow flexion/extension, forearm pronation/supination,
#: wrist flexion/extension
RUPERT5_DAMPING = (0.01, 0.015, 0.03, 0.02, 0.02)
RUPERT5_STIFFNESS = (0.005, 0.02, 0.01, 0.005, 0.01)
ELBOW = {"inertia": 0.02, "damping": 0.03, "stiffness": 0.01, "gravity_gain": 0.02}   # eq. 21 text


RESET = In("reset", width=1, dtype="any", rate="any", doc="nonzero: back to the initial state")


class Joint(Block):
    """Exoskeleton joint(s) driven by the PAM and FES torques (eq. 1, 2, 21, 22, 25).

    M·θ'' + B·θ' + K·θ + G(θ) = b_p·τ_p − b_FES·τ_FES          (eq. 1 with Δτ = 0, eq. 22)
    G(θ) = g·θ (linearised, eq. 21) or g·sin θ;  per DOF, M, B, K diagonal (eq. 2)
    State [θ, θ'] per DOF. With linearised gravity the model is linear and is discretised
    exactly for inputs held over a sample (zero-order hold): x(k+1) = Φ·x(k) + Γ·τ(k),
    Φ = e^(A·Ts), Γ = ∫₀^Ts e^(A·s) ds · B — the same as scipy.signal.cont2discrete(zoh), not
    forward Euler. With sin θ no exact discretisation exists; each sample is integrated with
    classical RK4 in `substeps` steps, the torques held. The outputs are the state at sample k
    (no direct feedthrough from the torques: the joint breaks feedback loops).

    Defaults: the elbow of eq. 21: M = 0.02, B = 0.03, K = 0.01, G = 0.02·θ, which give the
    stiffness row −(K + g)/M = −1.5 of eq. 21. Eq. 25 prints −0.48 instead, which no stated
    coefficient gives; reach it with stiffness: 0.0096, gravity_gain: 0 (then (K + g)/M = 0.48).
    The default follows the stated coefficients. preset: rupert5 is the 5-DOF version with the
    B and K of eq. 2 (M and g, which the paper leaves to the subject, from inertia/gravity_gain).
    Signs as eq. 1: the PAM pulls towards +θ, FES towards −θ.
    """

    type = "joint"
    cache_data = True       # the design (scipy) and the lifted model are cached with the graph
    domain = "plant"
    params = (
        Param("preset", "choice", default="none", choices=("none", "rupert5"),
              doc="rupert5: 5 DOF with B and K of eq. 2 (then leave damping and stiffness out)"),
        Param("inertia", "vector", default=ELBOW["inertia"], unit="kg·m²", range="(0, inf)", doc="M per DOF"),
        Param("damping", "vector", default=ELBOW["damping"], unit="N·m·s/rad", range="[0, inf)", doc="B per DOF"),
        Param("stiffness", "vector", default=ELBOW["stiffness"], unit="N·m/rad", range="[0, inf)", doc="K per DOF"),
        Param("gravity", "choice", default="linear", choices=("linear", "sin"),
              doc="G(θ) = g·θ (eq. 21) or g·sin θ"),
        Param("gravity_gain", "vector", default=ELBOW["gravity_gain"], unit="N·m", range="[0, inf)",
              doc="g per DOF (m·g·l for sin θ)"),
        Param("b_p", "vector", default=1.0, range="[0, inf)", doc="PAM torque coefficient B_p (eq. 22)"),
        Param("b_fes", "vector", default=1.0, range="[0, inf)", doc="FES torque coefficient B_FES (eq. 22)"),
        Param("initial", "vector", default=0.0, unit="rad", doc="θ(0), also the state a reset returns to"),
        Param("initial_velocity", "vector", default=0.0, unit="rad/s", doc="θ'(0)"),
        Param("substeps", "int", default=1, range="[1, 1000]", doc="RK4 steps per sample (gravity: sin)"),
        Param("external_reset", "choice", default="none", choices=("none", "level"),
              doc="level: a `reset` input; where it is nonzero the joint is back at its initial state"),
    )
    sample_time = "inherited from the torque inputs (the base rate in the paper: 1 kHz)"

    # -- the joint's coefficients, per DOF --
    def coefficients(self) -> dict:
        p = self.p
        values = {"inertia": p.inertia, "damping": p.damping, "stiffness": p.stiffness,
                  "gravity_gain": p.gravity_gain, "b_p": p.b_p, "b_fes": p.b_fes,
                  "initial": p.initial, "initial_velocity": p.initial_velocity}
        if p.preset == "rupert5":
            for name, table in (("damping", RUPERT5_DAMPING), ("stiffness", RUPERT5_STIFFNESS)):
                if not (len(values[name]) == 1 and values[name][0] == ELBOW[name]):
                    raise ParamError(name, "preset rupert5 sets damping and stiffness from eq. 2",
                                     "leave it out with preset: rupert5, or use preset: none")
                values[name] = np.asarray(table, dtype=np.float64)
        n = max(len(v) for v in values.values())
        if p.preset == "rupert5":
            n = 5
        for name, v in values.items():
            if len(v) not in (1, n):
                raise ParamError(name, f"{len(v)} values for {n} degrees of freedom",
                                 f"1 value (for every DOF) or {n}")
            values[name] = np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)).copy()
        return values

    @property
    def dof(self) -> int:
        return len(self.coefficients()["inertia"])

    optional_ports = (RESET,)

    def ports(self):
        n = self.dof
        ins = [In("tau_p", width=n, doc="PAM torque τ_p (eq. 23)", unit="N·m"),
               In("tau_fes", width=n, doc="FES torque τ_FES (eq. 24)", unit="N·m")]
        if self.p.external_reset == "level":
            ins.append(RESET)
        return ins, [Out("angle", width=n, doc="θ", unit="rad"), Out("velocity", width=n, doc="θ'", unit="rad/s")]

    def output_widths(self, in_widths):
        n = self.dof
        return {"angle": n, "velocity": n}

    def check(self, ctx):
        self.coefficients()

    def data(self, ctx):
        c = self.coefficients()
        n = len(c["inertia"])
        phi, gamma = np.zeros((n, 2, 2)), np.zeros((n, 2))
        if self.p.gravity == "linear":
            phi, gamma = zoh(c["inertia"], c["damping"], c["stiffness"] + c["gravity_gain"], 1.0 / ctx.fs)
        return {"phi": phi, "gamma": gamma, "sin_gravity": self.p.gravity == "sin",
                "mbkg": np.stack([c["inertia"], c["damping"], c["stiffness"], c["gravity_gain"]], axis=1),
                "bp": c["b_p"], "bfes": c["b_fes"], "ts": 1.0 / ctx.fs, "substeps": self.p.substeps,
                "x0": np.stack([c["initial"], c["initial_velocity"]], axis=1)}

    def state(self, ctx):
        """x: [θ, θ'] per DOF (starts at the initial state)."""
        c = self.coefficients()
        return {"x": np.stack([c["initial"], c["initial_velocity"]], axis=1)}

    @compiled
    def output(x, x0, reset, angle, velocity):
        if reset[0] != 0:          # element by element: a 2-D slice assignment costs ~4 s of compile
            for j in range(x.shape[0]):
                x[j, 0] = x0[j, 0]
                x[j, 1] = x0[j, 1]
        for j in range(angle.size):
            angle[j] = x[j, 0]
            velocity[j] = x[j, 1]

    @compiled
    def update(phi, gamma, sin_gravity, mbkg, bp, bfes, ts, substeps, x, tau_p, tau_fes):
        for j in range(x.shape[0]):
            tau = bp[j] * tau_p[j] - bfes[j] * tau_fes[j]          # eq. 1: τ_p − τ_FES
            if sin_gravity:
                _rk4(mbkg[j], tau, ts, substeps, x[j])
            else:
                th = phi[j, 0, 0] * x[j, 0] + phi[j, 0, 1] * x[j, 1] + gamma[j, 0] * tau
                om = phi[j, 1, 0] * x[j, 0] + phi[j, 1, 1] * x[j, 1] + gamma[j, 1] * tau
                x[j, 0] = th
                x[j, 1] = om


def zoh(inertia, damping, stiffness, ts):
    """Exact discretisation of M θ'' + B θ' + K θ = τ per DOF for τ held over ts:
    the matrix exponential of [[A, b], [0, 0]]·ts (Van Loan), A = [[0, 1], [−K/M, −B/M]]."""
    from scipy.linalg import expm
    n = len(inertia)
    phi, gamma = np.zeros((n, 2, 2)), np.zeros((n, 2))
    for j in range(n):
        m = np.zeros((3, 3))
        m[0, 1] = 1.0
        m[1, 0] = -stiffness[j] / inertia[j]
        m[1, 1] = -damping[j] / inertia[j]
        m[1, 2] = 1.0 / inertia[j]
        e = expm(m * ts)
        phi[j], gamma[j] = e[:2, :2], e[:2, 2]
    return phi, gamma


@compiled_helper(inline=False)
def _accel(p, tau, th, om):
    return (tau - p[1] * om - p[2] * th - p[3] * math.sin(th)) / p[0]


@compiled_helper(inline=False)
def _rk4(p, tau, ts, substeps, xj):
    """Classical RK4 over one sample for the joint with G = g·sin θ (p = [M, B, K, g])."""
    h = ts / substeps
    th, om = xj[0], xj[1]
    for _ in range(substeps):
        k1t, k1o = om, _accel(p, tau, th, om)
        k2t, k2o = om + 0.5 * h * k1o, _accel(p, tau, th + 0.5 * h * k1t, om + 0.5 * h * k1o)
        k3t, k3o = om + 0.5 * h * k2o, _accel(p, tau, th + 0.5 * h * k2t, om + 0.5 * h * k2o)
        k4t, k4o = om + h * k3o, _accel(p, tau, th + h * k3t, om + h * k3o)
        th += h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t)
        om += h / 6.0 * (k1o + 2.0 * k2o + 2.0 * k3o + k4o)
    xj[0] = th
    xj[1] = om
