"""The pneumatic artificial muscle: three-element model with its valve (eq. 3, Table 1) and the
joint torque it produces through a pulley (eq. 23)."""
import math

import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled, compiled_helper

#: Table 1: F0 [N], F1 [N/kPa], K0 [N/mm], K1 [N/mm/kPa], B0, B1 inflation, B0, B1 deflation
#: [N·s/mm, N·s/mm/kPa]. The paper gives no units; x in mm and P in kPa fit the magnitudes.
TABLE1 = {
    "shoulder_flexion": (269.5, 1.71, 8.65, 0.0505, 1.31, 0.008, 0.68, 0.0009),
    "humeral_rotation": (130.3, 0.98, 6.11, 0.0295, 0.88, 0.005, 0.48, 0.0006),
    "elbow_extension": (160.7, 1.23, 6.56, 0.0341, 0.98, 0.006, 0.53, 0.0007),
    "forearm_pronation": (120.3, 0.86, 5.48, 0.0265, 0.76, 0.004, 0.42, 0.0005),
    "wrist_extension": (115.1, 0.81, 5.73, 0.0243, 0.73, 0.004, 0.39, 0.0005),
}
COEFFICIENT_NAMES = ("F0", "F1", "K0", "K1", "B0 inflation", "B1 inflation", "B0 deflation", "B1 deflation")
G = 9.81

_PRESET = Param("preset", "choice", default="elbow_extension", choices=tuple(TABLE1) + ("custom",),
                doc="a row of Table 1, or custom (then give coefficients)")
_COEFFICIENTS = Param("coefficients", "vector", default=(0.0,) * 8,
                      doc="[F0, F1, K0, K1, B0i, B1i, B0d, B1d] in Table 1's units (preset: custom only)")


def table_row(p) -> np.ndarray:
    """The 8 coefficients of eq. 3 from preset/coefficients, with the rules between them."""
    given = not np.all(np.asarray(p.coefficients) == 0.0)
    if p.preset != "custom":
        if given:
            raise ParamError("coefficients", f"given together with preset {p.preset}",
                             "leave coefficients out, or set preset: custom")
        return np.asarray(TABLE1[p.preset], dtype=np.float64)
    if len(p.coefficients) != 8:
        raise ParamError("coefficients", f"expected the 8 coefficients of a Table 1 row, got {len(p.coefficients)}",
                         "[F0, F1, K0, K1, B0 inflation, B1 inflation, B0 deflation, B1 deflation]")
    return np.asarray(p.coefficients, dtype=np.float64)


def check_positive_over(row, lo, hi, param="coefficients"):
    """K(P), B_inflation(P), B_deflation(P) must be positive over the whole pressure range."""
    for (c0, c1), what in (((row[2], row[3]), "stiffness K(P) = K0 + K1·P"),
                           ((row[4], row[5]), "inflation damping B(P) = B0i + B1i·P"),
                           ((row[6], row[7]), "deflation damping B(P) = B0d + B1d·P")):
        for pressure in (lo, hi):
            value = c0 + c1 * pressure
            if not value > 0:
                raise ParamError(param, f"the {what} is {value:.6g} at P = {pressure:g} kPa: "
                                 "an unphysical muscle", "coefficients giving K(P) > 0 and B(P) > 0 "
                                 f"for P in [{lo:g}, {hi:g}] kPa")


COMMAND = In("command", width=1, doc="pressure command P_c", unit="kPa")
RESET = In("reset", width=1, dtype="any", rate="any", doc="nonzero: back to the initial state")
PRESSURE = Out("pressure", width=1, doc="P", unit="kPa")
CONTRACTION = Out("contraction", width=1, doc="x", unit="mm")
VELOCITY = Out("velocity", width=1, doc="x'", unit="mm/s")
FORCE = Out("force", width=1, doc="F(P) − K(P)·x − B(P)·x', the pull on the load", unit="N")


class Pam(Block):
    """Pneumatic artificial muscle on its load, with the proportional valve (eq. 3, Table 1).

    valve:  τ_v·P' = P_c − P,   P_c = the command clipped to [P_min, P_max]  (so P stays inside)
    muscle: M·(x'' + g) + B(P)·x' + K(P)·x = F(P)                             (eq. 3)
            F(P) = F0 + F1·P,  K(P) = K0 + K1·P,  B(P) = B0i + B1i·P inflating (P' > 0),
            B0d + B1d·P deflating (P' < 0; the last mode is kept while P' = 0)
    x = axial contraction [mm] (0 = fully deflated), P [kPa], M = load mass [kg], forces in N.
    Outputs: pressure P, contraction x, velocity x', and force = F(P) − K(P)·x − B(P)·x', the
    pull the muscle exerts on its load (= M·(x'' + g), the bracket of eq. 23).
    The command is held over each sample; P(t) then follows its exact exponential, and x is
    integrated with classical RK4 in substeps chosen at load time so that h·|λ| ≤ 0.05 for the
    fastest eigenvalue λ of the muscle over the pressure range (the model is bilinear in P and x:
    no exact discretisation exists). Starts at rest (x at equilibrium for P_min) or deflated (x = 0).
    """

    type = "pam"
    domain = "plant"
    params = (
        _PRESET, _COEFFICIENTS,
        Param("mass", "float", default=10.0, unit="kg", range="(0, inf)",
              doc="load mass M of eq. 3 (the test bench's; not given in the paper)"),
        Param("valve_time_constant", "float", default=0.04, unit="s", range="(0, inf)",
              doc="τ_v of the proportional valve and tube (not given in the paper)"),
        Param("pressure_limits", "vector", default=(0.0, 600.0), unit="kPa", range="[0, inf)",
              doc="[P_min, P_max]: supply range of the valve"),
        Param("gravity", "float", default=G, unit="m/s²", range="[0, inf)", doc="g of eq. 3 (0: horizontal)"),
        Param("muscle", "choice", default="bench", choices=("bench", "joint"),
              doc="bench: eq. 3 on the load mass; joint: the muscle pulls a joint whose motion sets its "
                  "contraction (pam_torque), so only the valve is simulated and only pressure is output"),
        Param("start", "choice", default="rest", choices=("rest", "deflated"),
              doc="initial x: static equilibrium at P_min, or 0"),
        Param("external_reset", "choice", default="none", choices=("none", "level"),
              doc="level: a `reset` input; where it is nonzero the muscle is back at its initial state"),
    )
    sample_time = "inherited from the command (the valve's rate)"
    optional_ports = (RESET, CONTRACTION, VELOCITY, FORCE)

    def ports(self):
        ins = [COMMAND] + ([RESET] if self.p.external_reset == "level" else [])
        outs = [PRESSURE] + ([CONTRACTION, VELOCITY, FORCE] if self.p.muscle == "bench" else [])
        return ins, outs

    def limits(self):
        lim = self.p.pressure_limits
        if len(lim) != 2:
            raise ParamError("pressure_limits", f"expected [P_min, P_max], got {len(lim)} values",
                             "two pressures [P_min, P_max] in kPa")
        if not lim[0] < lim[1]:
            raise ParamError("pressure_limits", f"[{lim[0]:g}, {lim[1]:g}] kPa is inverted or empty",
                             "[P_min, P_max] with P_min < P_max")
        return float(lim[0]), float(lim[1])

    def check(self, ctx):
        lo, hi = self.limits()
        check_positive_over(table_row(self.p), lo, hi)

    def substeps(self, fs: float) -> int:
        row, (lo, hi) = table_row(self.p), self.limits()
        fastest = 0.0
        for c0, c1 in ((row[4], row[5]), (row[6], row[7])):
            for pressure in (lo, hi):
                b = (c0 + c1 * pressure) * 1000.0 / self.p.mass
                k = (row[2] + row[3] * pressure) * 1000.0 / self.p.mass
                disc = complex(b * b - 4.0 * k) ** 0.5
                fastest = max(fastest, abs((-b - disc) / 2.0), abs((-b + disc) / 2.0))
        return max(1, int(math.ceil(fastest / fs / 0.05)))

    def initial_state(self) -> np.ndarray:
        row, (lo, _) = table_row(self.p), self.limits()
        x = 0.0
        if self.p.start == "rest":
            x = (row[0] + row[1] * lo - self.p.mass * self.p.gravity) / (row[2] + row[3] * lo)
        return np.array([lo, x, 0.0, 0.0])     # P, x, x', mode (0 deflating, 1 inflating)

    def data(self, ctx):
        lo, hi = self.limits()
        return {"row": table_row(self.p), "plim": np.array([lo, hi]), "mass": self.p.mass,
                "grav": self.p.gravity, "decay": math.exp(-1.0 / (ctx.fs * self.p.valve_time_constant)),
                "ts": 1.0 / ctx.fs, "n_sub": self.substeps(ctx.fs) if self.p.muscle == "bench" else 0,
                # e^(−t/τ_v) at the RK4 stage times t = j·h/2 of a sample (the same every sample)
                "stage_decay": np.exp(-np.arange(2 * self.substeps(ctx.fs) + 1) * (0.5 / ctx.fs / self.substeps(ctx.fs))
                                      / self.p.valve_time_constant),
                "s0": self.initial_state()}

    def state(self, ctx):
        """s: [P, x, x', mode] (mode 1 = inflating, 0 = deflating)."""
        return {"s": self.initial_state()}

    @compiled
    def output(row, s, s0, reset, pressure, contraction, velocity, force):
        if reset[0] != 0:
            for i in range(s.size):
                s[i] = s0[i]
        pressure[0] = s[0]
        contraction[0] = s[1]
        velocity[0] = s[2]
        force[0] = _pull(row, s[0], s[1], s[2], s[3])

    @compiled
    def update(row, plim, mass, grav, decay, stage_decay, ts, n_sub, s, command):
        pc = min(max(command[0], plim[0]), plim[1])
        p0 = s[0]
        if pc > p0:
            s[3] = 1.0
        elif pc < p0:
            s[3] = 0.0
        if n_sub > 0:
            _rk4_muscle(row, mass, grav, stage_decay, pc, p0, ts, n_sub, s)
        s[0] = pc + (p0 - pc) * decay


@compiled_helper(inline=False)
def _damping(row, p, mode):
    if mode > 0.5:
        return row[4] + row[5] * p
    return row[6] + row[7] * p


@compiled_helper(inline=False)
def _pull(row, p, x, v, mode):
    """F(P) − K(P)·x − B(P)·x' [N] (x in mm, x' in mm/s)."""
    return row[0] + row[1] * p - (row[2] + row[3] * p) * x - _damping(row, p, mode) * v


@compiled_helper(inline=False)
def _accel(row, mass, grav, p, x, v, mode):
    """x'' [mm/s²] from eq. 3: M·x''/1000 = F − K·x − B·x' − M·g (forces in N, x in mm)."""
    return 1000.0 * (_pull(row, p, x, v, mode) - mass * grav) / mass


@compiled_helper(inline=False)
def _rk4_muscle(row, mass, grav, stage_decay, pc, p0, ts, n_sub, s):
    """Integrate x over one sample; P(t) = P_c + (P0 − P_c)·e^(−t/τ_v) exactly at each stage
    (stage_decay[j] = e^(−j·h/2/τ_v))."""
    h = ts / n_sub
    x, v, mode = s[1], s[2], s[3]
    for i in range(n_sub):
        pa = pc + (p0 - pc) * stage_decay[2 * i]
        pm = pc + (p0 - pc) * stage_decay[2 * i + 1]
        pb = pc + (p0 - pc) * stage_decay[2 * i + 2]
        k1x, k1v = v, _accel(row, mass, grav, pa, x, v, mode)
        k2x, k2v = v + 0.5 * h * k1v, _accel(row, mass, grav, pm, x + 0.5 * h * k1x, v + 0.5 * h * k1v, mode)
        k3x, k3v = v + 0.5 * h * k2v, _accel(row, mass, grav, pm, x + 0.5 * h * k2x, v + 0.5 * h * k2v, mode)
        k4x, k4v = v + h * k3v, _accel(row, mass, grav, pb, x + h * k3x, v + h * k3v, mode)
        x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    s[1] = x
    s[2] = v


class PamTorque(Block):
    """Joint torque of a PAM pulling through a pulley of radius r (eq. 23).

    τ_p = max(F(P) − K(P)·x_p − B(P)·x_p', 0) · r                      (eq. 23)
    x_p = x_0 + 1000·r·θ [mm],  x_p' = 1000·r·θ' [mm/s]   (the cable follows the joint)
    The muscle's contraction is imposed by the joint it pulls: turning the joint by θ towards the
    PAM's side (+θ in eq. 1) shortens it by r·θ. x_0 is its contraction at θ = 0: `slack` mounts
    it where the unpressurised muscle just pulls nothing (x_0 = F0/K0), so a joint at rest with
    no pressure feels no torque; a PAM only pulls, so a slack cable gives 0. Inflation or deflation
    damping follows the sign of the pressure change since the last sample (kept while it is 0).
    Coefficients from Table 1 as in `pam`. The paper gives no radius; the joint coefficients of
    eq. 2/21 are small, so a graph picks r to match them (see the subject profiles).
    """

    type = "pam_torque"
    domain = "plant"
    params = (
        _PRESET, _COEFFICIENTS,
        Param("radius", "float", default=0.02, unit="m", range="(0, inf)", doc="pulley radius r"),
        Param("mount", "choice", default="slack", choices=("slack", "offset"),
              doc="x_0 = F0/K0 (slack at θ = 0 without pressure), or the given offset"),
        Param("offset", "float", default=0.0, unit="mm", range="[0, inf)", doc="x_0 when mount: offset"),
    )
    inputs = (In("pressure", width=1, doc="P (from pam.pressure)", unit="kPa"),
              In("angle", width=1, doc="joint angle θ", unit="rad"),
              In("velocity", width=1, doc="joint velocity θ'", unit="rad/s"))
    outputs = (Out("torque", width=1, doc="τ_p", unit="N·m"),
               Out("tension", width=1, doc="the cable's pull", unit="N"))

    def x0(self) -> float:
        row = table_row(self.p)
        return row[0] / row[2] if self.p.mount == "slack" else self.p.offset

    def check(self, ctx):
        row = table_row(self.p)
        if not (row[2] > 0):
            raise ParamError("coefficients", f"K0 = {row[2]:g} N/mm: an unphysical muscle", "K0 > 0")

    def data(self, ctx):
        return {"row": table_row(self.p), "radius": self.p.radius, "x0": self.x0()}

    def state(self, ctx):
        """last: [previous pressure (NaN before the first sample), mode (1 inflating)]."""
        return {"last": np.array([np.nan, 0.0])}

    @compiled
    def step(row, radius, x0, last, pressure, angle, velocity, torque, tension):
        p = pressure[0]
        if not math.isnan(last[0]):
            if p > last[0]:
                last[1] = 1.0
            elif p < last[0]:
                last[1] = 0.0
        last[0] = p
        xp = x0 + 1000.0 * radius * angle[0]
        vp = 1000.0 * radius * velocity[0]
        pull = _pull(row, p, xp, vp, last[1])
        if pull < 0.0:
            pull = 0.0                       # a PAM only pulls: a slack cable
        tension[0] = pull
        torque[0] = pull * radius
