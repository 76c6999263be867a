import functools
import math

import numpy as np

from blocks.control.posture_rms import POSTURES
from blocks.signal.rng import next_normal, seed_state
from blocks.stimulation.layout import columns_param, read_layout, read_pad_set, rows_param
from pipeline.block import Block, In, Out, Param, ParamError, compiled, compiled_helper

#: the muscles under each array; `ARMS` says which joints each one moves, and how
FLEXOR_MUSCLES = ("FDS index", "FDS middle", "FDS ring", "FDS little",
                  "FDP index", "FDP middle", "FDP ring", "FDP little", "FCR", "FCU")
EXTENSOR_MUSCLES = ("EDC index", "EDC middle", "EDC ring", "EDC little", "EIP", "EDM", "ECRB", "ECU")
FINGER_MUSCLES = {"flexor": 8, "extensor": 6}        # the others move the wrist
JOINT_LIMITS = ((-20.0, 90.0), (0.0, 105.0))          # ° [MCP, PIP]: extension … flexion
KNEE = 10.0                                           # ° over which a joint limit is reached softly
REST = (30.0, 40.0)                                   # ° [MCP, PIP] at rest: a stroke hand's flexor tone
STIFFNESS = (1.0, 0.8)                                # passive stiffness [MCP, PIP], relative
STRENGTH = 60.0                                       # torque of a fully recruited muscle, in stiffness·°
PAPER_SUBJECT1 = {"grasp": {"pads": ["A1", "A4", "B2", "B3", "B4", "C2"], "current": 10.0},
                  "release": {"pads": ["E3", "E4", "F2", "F3", "F4", "G1", "G2", "G3", "H2"], "current": 13.0}}


def _nominal_arms(array: str) -> np.ndarray:
    """8 joints × muscles: the share of each muscle's torque at each joint (flexion positive).

    FDS flexes a finger's PIP more than its MCP, FDP the other way round, and FDP's middle, ring
    and little parts share a belly (each pulls its neighbours a little); EDC extends the MCP more
    than the PIP, and the juncturae tendinum couple neighbouring fingers; EIP and EDM add to the
    index and little finger. The wrist muscles move no finger joint themselves, but a flexed wrist
    opens the fingers and an extended one closes them (tenodesis)."""
    if array == "flexor":
        arms = np.zeros((8, len(FLEXOR_MUSCLES)))
        for k in range(4):
            arms[2 * k, k], arms[2 * k + 1, k] = 0.35, 0.65               # FDS
            arms[2 * k, 4 + k], arms[2 * k + 1, 4 + k] = 0.6, 0.4         # FDP
            for n in (k - 1, k + 1):
                if k >= 1 and 1 <= n <= 3:                                  # FDP's common belly
                    arms[2 * n, 4 + k] += 0.1
                    arms[2 * n + 1, 4 + k] += 0.07
        arms[0::2, 8], arms[1::2, 8] = (-0.2, -0.15, -0.1, -0.05), (-0.15, -0.1, -0.07, -0.03)   # FCR
        arms[0::2, 9], arms[1::2, 9] = (-0.05, -0.1, -0.15, -0.2), (-0.03, -0.07, -0.1, -0.15)   # FCU
        return arms
    arms = np.zeros((8, len(EXTENSOR_MUSCLES)))
    for k in range(4):
        arms[2 * k, k], arms[2 * k + 1, k] = -0.6, -0.4                   # EDC
        for n in (k - 1, k + 1):
            if 0 <= n <= 3:                                                 # juncturae tendinum
                arms[2 * n, k] -= 0.12
                arms[2 * n + 1, k] -= 0.05
    arms[0, 4], arms[1, 4] = -0.6, -0.4                                     # EIP (index)
    arms[6, 5], arms[7, 5] = -0.6, -0.4                                     # EDM (little)
    arms[0::2, 6], arms[1::2, 6] = (0.2, 0.15, 0.1, 0.05), (0.12, 0.1, 0.07, 0.03)       # ECRB
    arms[0::2, 7], arms[1::2, 7] = (0.05, 0.1, 0.15, 0.2), (0.03, 0.07, 0.1, 0.12)       # ECU
    return arms


def _limits():
    lo = np.tile([JOINT_LIMITS[0][0], JOINT_LIMITS[1][0]], 4).astype(np.float64)
    hi = np.tile([JOINT_LIMITS[0][1], JOINT_LIMITS[1][1]], 4).astype(np.float64)
    return lo, hi


def _unlimit(angle, lo, hi):
    """The inverse of the soft joint limit (`_limit`): the unlimited angle that gives `angle`."""
    if angle > hi - KNEE:
        return hi - KNEE - KNEE * math.log((hi - angle) / KNEE)
    if angle < lo + KNEE:
        return lo + KNEE + KNEE * math.log((angle - lo) / KNEE)
    return angle


def _design_point(value, param: str, layout) -> tuple:
    """(pad indices, current) of a grasp/release preset {pads: [...], current: mA}."""
    if not isinstance(value, dict) or set(value) != {"pads", "current"}:
        raise ParamError(param, f"expected {{pads: [...], current: mA}}, got {value!r}",
                         "a mapping with pads (labels on the array) and current (mA), e.g. the "
                         "profile's grasp: or release:")
    current = value["current"]
    if isinstance(current, bool) or not isinstance(current, (int, float)) or not 0 < current <= 15:
        raise ParamError(param, f"current {current!r} is not a stimulation amplitude", "a current in (0, 15] mA")
    pads = read_pad_set(layout, value["pads"], param)
    if len(pads) < 2:
        raise ParamError(param, f"{len(pads)} pad", "at least 2 pads (the matrix scan's sets have 2 … 12)")
    return pads, float(current)


def _place(rng, positions, pads, current, finger_muscles, muscles):
    """Motor points, spread, coupling, threshold and saturation of one array's muscles, placed so
    that the preset's pads at its current recruit every finger muscle half-way, and the wrist
    muscles (under other pads) barely. Also the recruitment they then have."""
    spread = rng.uniform(0.55, 0.85, muscles)
    gain = rng.uniform(0.8, 1.2, muscles)
    motor = np.zeros((muscles, 2))
    order = list(rng.permutation(list(pads)))
    for j in range(finger_muscles):               # under one preset pad, or between several
        mine = order[j::finger_muscles] if len(order) > finger_muscles else [order[j % len(order)]]
        motor[j] = positions[mine].mean(axis=0) + rng.uniform(-0.35, 0.35, 2)
    others = [p for p in range(len(positions)) if p not in set(pads)] or list(pads)
    for j in range(finger_muscles, muscles):
        motor[j] = positions[rng.choice(others)] + rng.uniform(-0.3, 0.3, 2)
    pad_current = np.zeros(len(positions))
    pad_current[list(pads)] = current / len(pads)
    distance2 = ((positions[None, :, :] - motor[:, None, :]) ** 2).sum(axis=2)
    drive = gain * (pad_current[None, :] / (1.0 + distance2 / spread[:, None] ** 2)).sum(axis=1)
    threshold, span = np.zeros(muscles), np.zeros(muscles)
    for j in range(muscles):
        if j < finger_muscles:
            threshold[j] = drive[j] * rng.uniform(0.45, 0.65)
            span[j] = (drive[j] - threshold[j]) / rng.uniform(0.45, 0.65)
        else:
            threshold[j] = drive[j] * rng.uniform(0.9, 1.0)
            span[j] = threshold[j] * rng.uniform(0.6, 1.0)
    recruited = np.array([_smoothstep((drive[j] - threshold[j]) / span[j]) for j in range(muscles)])
    return {"motor": motor, "spread": spread, "gain": gain, "threshold": threshold, "span": span}, recruited


@functools.lru_cache(maxsize=64)
def _anatomy(seed, grasp, release, flexor, extensor):
    """The subject's anatomy (arrays for `static_posture`), deterministic from its arguments."""
    rng = np.random.default_rng(seed)
    lo, hi = _limits()
    layouts = {"flexor": flexor, "extensor": extensor}
    presets = {"flexor": (grasp, POSTURES["grasp"]), "extensor": (release, POSTURES["release"])}
    for _ in range(100):
        rest = np.tile(REST, 4) + rng.normal(0.0, 4.0, 8)
        stiffness = np.tile(STIFFNESS, 4) * rng.uniform(0.85, 1.15, 8)
        parts, plausible = [], True
        for array in ("flexor", "extensor"):
            (pads, current), posture = presets[array]
            arms = _nominal_arms(array)
            muscles = arms.shape[1]
            geometry, recruited = _place(rng, layouts[array].positions, pads, current,
                                         FINGER_MUSCLES[array], muscles)
            strength = STRENGTH * rng.uniform(0.8, 1.2, muscles)
            target = np.array([_unlimit(a, lo[q], hi[q]) for q, a in enumerate(np.tile(posture, 4))])
            # each joint's moment arms scaled so that the preset gives the desired posture exactly
            scale = stiffness * (target - rest) / (arms @ (strength * recruited))
            plausible &= bool(np.all(scale > 0.25) and np.all(scale < 4.0))
            parts.append(dict(geometry, torque=arms * scale[:, None] * strength[None, :],
                              array=np.full(muscles, 0 if array == "flexor" else 1, np.int64)))
        if plausible:
            break
    else:
        raise ParamError("grasp", "no plausible anatomy makes these presets give the grasp and release "
                         "postures", "pads and currents that can recruit the finger muscles, e.g. the "
                         "paper's (the profile's grasp: and release:)")
    joined = {key: np.concatenate([part[key] for part in parts], axis=-1 if key == "torque" else 0)
              for key in parts[0]}
    return dict(joined, rest=rest, stiffness=stiffness, lo=lo, hi=hi,
                flexor_positions=flexor.positions, extensor_positions=extensor.positions)


def hand_anatomy(params) -> dict:
    """The anatomy a hand_model with these parameters simulates (for tests and benchmarks that
    evaluate `static_posture` directly): arrays keyed as static_posture's arguments."""
    flexor = read_layout(params.flexor_rows, params.flexor_columns, "flexor_rows")
    extensor = read_layout(params.extensor_rows, params.extensor_columns, "extensor_rows")
    grasp = _design_point(params.grasp, "grasp", flexor)
    release = _design_point(params.release, "release", extensor)
    return _anatomy(int(params.seed), grasp, release, flexor, extensor)


@compiled_helper(cache=True)        # also called from Python, by data()
def _smoothstep(x):
    """S(x) = 3x² − 2x³ on [0, 1], 0 below, 1 above: recruitment from threshold to saturation."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * (3.0 - 2.0 * x)


@compiled_helper
def _limit(z, lo, hi):
    """Soft joint limits: z itself within the range, approaching lo and hi exponentially over KNEE."""
    if z > hi - KNEE:
        return hi - KNEE * math.exp(-(z - (hi - KNEE)) / KNEE)
    if z < lo + KNEE:
        return lo + KNEE * math.exp((z - (lo + KNEE)) / KNEE)
    return z


@compiled_helper
def recruitment(motor, spread, gain, threshold, span, array, flexor_positions, extensor_positions,
                flexor, extensor, j):
    """R_j: the recruitment of muscle j (0 … 1, before fatigue) by the pad currents of its array."""
    positions = flexor_positions if array[j] == 0 else extensor_positions
    currents = flexor if array[j] == 0 else extensor
    drive = 0.0
    for p in range(currents.size):
        i = currents[p]
        if i > 0.0:
            dr = positions[p, 0] - motor[j, 0]
            dc = positions[p, 1] - motor[j, 1]
            drive += i / (1.0 + (dr * dr + dc * dc) / (spread[j] * spread[j]))
    return _smoothstep((gain[j] * drive - threshold[j]) / span[j])


@compiled_helper
def settle(torque, activation, rest, stiffness, lo, hi, out):
    """φ*_q = L_q(rest_q + Σ_j A_qj · a_j / κ_q): the posture the activations a_j hold."""
    for q in range(out.size):
        acc = 0.0
        for j in range(activation.size):
            acc += torque[q, j] * activation[j]
        out[q] = _limit(rest[q] + acc / stiffness[q], lo[q], hi[q])


@compiled_helper(inline=False, cache=True)
def static_posture(motor, spread, gain, threshold, span, array, torque, rest, stiffness, lo, hi,
                   flexor_positions, extensor_positions, flexor, extensor, fatigue, activation, out):
    """out = φ*, the posture the hand settles to under these pad currents (no noise), and
    activation = R_j·(1 − F_j) of each muscle."""
    for j in range(motor.shape[0]):
        activation[j] = recruitment(motor, spread, gain, threshold, span, array, flexor_positions,
                                    extensor_positions, flexor, extensor, j) * (1.0 - fatigue[j])
    settle(torque, activation, rest, stiffness, lo, hi, out)


ANATOMY = ("motor", "spread", "gain", "threshold", "span", "array", "torque", "rest", "stiffness",
           "lo", "hi", "flexor_positions", "extensor_positions")


class HandModel(Block):
    """A hand under FES (simulation): finger MCP/PIP angles from the pad currents of the flexor and extensor arrays.

    D_j = g_j · Σ_p i_p / (1 + |x_p − m_j|² / λ_j²)          drive at muscle j's motor point m_j
    R_j = S((D_j − θ_j) / w_j),  S(x) = 3x² − 2x³ on [0, 1]  recruitment: threshold θ_j, saturation θ_j + w_j
    φ*_q = L_q( rest_q + Σ_j A_qj · R_j · (1 − F_j) / κ_q )   the posture it settles to (L_q: soft joint limits)
    φ(k+1) = φ(k) + (1 − e^(−T/τ)) · (φ*(k) − φ(k)),   angles(k) = φ(k) + N(0, noise²)   (T = 1/rate)
    F_j(k+1) = F_j(k) + T · (R_j·(1 − F_j)/τ_f − (1 − R_j)·F_j/τ_r)        fatigue and recovery
    i_p: the current through pad p of the muscle's array (mA; flexor: FDS and FDP of the four
    fingers, FCR, FCU; extensor: EDC of the four fingers, EIP, EDM, ECRB, ECU), x_p its grid
    position (pad pitches). A pad recruits the muscles near it and, more weakly, those under its
    neighbours (λ ≈ 0.55–0.85 pitch): selectivity overlaps. A_qj: muscle j's torque at joint q
    (FDS flexes the PIP more, FDP the MCP; FDP's belly and EDC's juncturae couple neighbouring
    fingers; the wrist muscles open or close the fingers by tenodesis). angles: MCP and PIP of
    index, middle, ring and little finger, in degrees (posture_rms's order). No direct
    feedthrough: the currents of sample k move the fingers from sample k + 1 on (a plant, like
    Simulink's), so a posture sampled when the stimulation stops is still the stimulated one.
    The subject: `seed` draws the motor points, spreads, thresholds, strengths, rest posture and
    joint stiffness; the presets `grasp` and `release` ({pads, current}: the paper's matrix-scan
    result for the subject) place the finger muscles under those pads, set their thresholds so
    that those pads at that current recruit them half-way, and scale each joint's moment arms so
    that they give posture_rms's grasp and release postures: the paper's targets are good
    solutions. At k = 0 the state starts from the parameters (rest posture, initial_fatigue,
    noise_seed), so changing them before a run takes effect (the matrix scan carries fatigue
    from trial to trial this way).
    """

    type = "hand_model"
    domain = "plant"
    params = (
        Param("seed", "int", default=1, range="[0, inf)", doc="the subject's anatomy"),
        Param("grasp", "data", default=PAPER_SUBJECT1["grasp"],
              doc="{pads, current}: flexor pads and current (mA) that give the grasp posture (paper: subject 1 "
                  "A1 A4 B2 B3 B4 C2 at 10 mA)"),
        Param("release", "data", default=PAPER_SUBJECT1["release"],
              doc="{pads, current}: extensor pads and current that give the release posture"),
        rows_param("flexor_rows", "ABCD", "rows of the flexor (FPL) array"),
        columns_param("flexor_columns", "columns of the flexor array"),
        rows_param("extensor_rows", "EFGH", "rows of the extensor (EDC) array"),
        columns_param("extensor_columns", "columns of the extensor array"),
        Param("time_constant", "float", default=0.15, unit="s", range="[0, inf)",
              doc="τ of the fingers' response (0: the posture follows at once)"),
        Param("noise", "float", default=0.5, unit="°", range="[0, inf)",
              doc="standard deviation of the measured angles (glove and tremor), per sample"),
        Param("noise_seed", "int", default=0, range="[0, inf)", doc="seed of the measurement noise"),
        Param("fatigue_time", "float", default=300.0, unit="s", range="(0, inf)",
              doc="τ_f: a fully recruited muscle loses 1 − 1/e of its force after this long"),
        Param("recovery_time", "float", default=30.0, unit="s", range="(0, inf)",
              doc="τ_r: how fast fatigue recovers without stimulation"),
        Param("initial_fatigue", "vector", default=0.0, range="[0, 1)",
              doc="F_j at the start: one value, or one per muscle (flexor muscles, then extensor)"),
    )
    sample_time = "inherited from the pad currents (the stimulation rate)"

    def layouts(self):
        return (read_layout(self.p.flexor_rows, self.p.flexor_columns, "flexor_rows"),
                read_layout(self.p.extensor_rows, self.p.extensor_columns, "extensor_rows"))

    def ports(self):
        flexor, extensor = self.layouts()
        muscles = len(FLEXOR_MUSCLES) + len(EXTENSOR_MUSCLES)
        return ([In("flexor", width=flexor.size, doc="current through each flexor pad, row by row", unit="mA"),
                 In("extensor", width=extensor.size, doc="current through each extensor pad", unit="mA")],
                [Out("angles", width=8, doc="MCP, PIP of index, middle, ring, little finger", unit="°"),
                 Out("activation", width=muscles, doc="R_j·(1 − F_j) of each muscle at the last sample (flexor, then extensor)"),
                 Out("fatigue", width=muscles, doc="F_j of each muscle")])

    def output_widths(self, in_widths):
        muscles = len(FLEXOR_MUSCLES) + len(EXTENSOR_MUSCLES)
        return {"angles": 8, "activation": muscles, "fatigue": muscles}

    def check(self, ctx):
        muscles = len(FLEXOR_MUSCLES) + len(EXTENSOR_MUSCLES)
        if len(self.p.initial_fatigue) not in (1, muscles):
            raise ParamError("initial_fatigue", f"{len(self.p.initial_fatigue)} values for {muscles} muscles",
                             f"one value, or {muscles}: " + ", ".join(FLEXOR_MUSCLES + EXTENSOR_MUSCLES))
        hand_anatomy(self.p)

    def data(self, ctx):
        anatomy = hand_anatomy(self.p)
        muscles = anatomy["motor"].shape[0]
        dt = 1.0 / ctx.fs
        follow = 1.0 if self.p.time_constant == 0 else 1.0 - math.exp(-dt / self.p.time_constant)
        return dict(anatomy, follow=follow, dt=dt, fatigue_time=self.p.fatigue_time,
                    recovery_time=self.p.recovery_time, sigma=self.p.noise,
                    noise_key=seed_state(self.p.noise_seed),
                    fatigue0=np.broadcast_to(self.p.initial_fatigue, (muscles,)).astype(np.float64))

    def state(self, ctx):
        """phi: the angles without noise (the rest posture at first); settled: φ*, the posture
        the last currents hold; fat: F_j; act: the last activations; noise: the next sample's
        measurement noise; rng: its generator."""
        anatomy = hand_anatomy(self.p)
        muscles = anatomy["motor"].shape[0]
        return {"phi": anatomy["rest"].copy(), "settled": anatomy["rest"].copy(), "act": np.zeros(muscles),
                "noise": np.zeros(8),
                "rng": seed_state(self.p.noise_seed),
                "fat": np.broadcast_to(self.p.initial_fatigue, (muscles,)).astype(np.float64)}

    @compiled
    def output(k, rest, fatigue0, noise_key, sigma, phi, fat, act, noise, rng, angles, activation, fatigue):
        if k == 0:                                 # start from the parameters (see the docstring)
            for q in range(phi.size):
                phi[q] = rest[q]
            for j in range(fat.size):
                fat[j] = fatigue0[j]
            for i in range(rng.size):
                rng[i] = noise_key[i]
            for q in range(noise.size):
                noise[q] = sigma * next_normal(rng)
        for q in range(angles.size):
            angles[q] = phi[q] + noise[q]
        for j in range(fat.size):
            activation[j] = act[j]
            fatigue[j] = fat[j]

    @compiled
    def update(motor, spread, gain, threshold, span, array, torque, rest, stiffness, lo, hi,
               flexor_positions, extensor_positions, follow, dt, fatigue_time, recovery_time, sigma,
               phi, settled, fat, act, noise, rng, flexor, extensor):
        for j in range(motor.shape[0]):
            r = recruitment(motor, spread, gain, threshold, span, array, flexor_positions,
                            extensor_positions, flexor, extensor, j)
            act[j] = r * (1.0 - fat[j])
            fat[j] += dt * (r * (1.0 - fat[j]) / fatigue_time - (1.0 - r) * fat[j] / recovery_time)
        settle(torque, act, rest, stiffness, lo, hi, settled)       # φ*(k), then the lag
        for q in range(phi.size):
            phi[q] += follow * (settled[q] - phi[q])
            noise[q] = sigma * next_normal(rng)
