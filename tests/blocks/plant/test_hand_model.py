"""hand_model: the paper's pads and currents give the desired postures for subjects 1-3, the
recruitment is the closed form of the docstring (threshold, saturation, overlapping selectivity),
the fingers follow with the first-order lag, fatigue builds up under stimulation and recovers at
rest as the recursion says, the noise has the given spread and is seeded, and bad presets are
refused."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from blocks.control.posture_rms import POSTURES
from blocks.plant.hand_model import ANATOMY, HandModel, hand_anatomy, recruitment, static_posture
from blocks.stimulation.layout import read_layout
from pipeline.block import default_params
from pipeline.errors import UserError
from pipeline.testing import run_block
from pipeline.validation import load_model

ROOT = Path(__file__).resolve().parents[3]
RATE = 20.0
FLEXOR, EXTENSOR = read_layout("ABCD", 4), read_layout("EFGH", 4)


def subject(i):
    """The hand_model parameters of the paper's subject i (its profile's seed and targets)."""
    profile = yaml.safe_load((ROOT / "graphs" / "subjects" / f"subject{i}.yaml").read_text())
    params = default_params(HandModel)
    params.seed, params.grasp, params.release = profile["hand_seed"], profile["grasp"], profile["release"]
    return params, profile


def pad_currents(layout, pads, current):
    currents = np.zeros(layout.size)
    currents[[layout.labels.index(p) for p in pads]] = current / len(pads)
    return currents


def posture(anatomy, flexor=None, extensor=None, fatigue=None):
    out, muscles = np.zeros(8), len(anatomy["spread"])
    static_posture(*[anatomy[k] for k in ANATOMY], np.zeros(16) if flexor is None else flexor,
                   np.zeros(16) if extensor is None else extensor,
                   np.zeros(muscles) if fatigue is None else fatigue, np.zeros(muscles), out)
    return out


@pytest.mark.parametrize("i", [1, 2, 3])
def test_the_papers_pads_and_currents_give_the_desired_postures(i):
    params, profile = subject(i)
    anatomy = hand_anatomy(params)
    grasp = posture(anatomy, flexor=pad_currents(FLEXOR, profile["grasp"]["pads"], profile["grasp"]["current"]))
    release = posture(anatomy, extensor=pad_currents(EXTENSOR, profile["release"]["pads"], profile["release"]["current"]))
    assert np.allclose(grasp, np.tile(POSTURES["grasp"], 4), atol=1e-9)
    assert np.allclose(release, np.tile(POSTURES["release"], 4), atol=1e-9)
    # at rest the hand is flexed (a stroke hand's tone), far from both postures
    rest = posture(anatomy)
    assert np.allclose(rest, anatomy["rest"]) and 20 < rest[0::2].mean() < 40 and 30 < rest[1::2].mean() < 50
    # each subject is its own: the seed draws another anatomy
    assert not np.allclose(anatomy["motor"], hand_anatomy(subject(1 + i % 3)[0])["motor"])


def test_recruitment_is_the_closed_form_with_threshold_and_saturation():
    anatomy = hand_anatomy(default_params(HandModel))
    rng = np.random.default_rng(1)
    flexor, extensor = rng.uniform(0, 4, 16) * (rng.random(16) < 0.5), rng.uniform(0, 4, 16)
    for j in range(len(anatomy["spread"])):
        positions = anatomy["flexor_positions"] if anatomy["array"][j] == 0 else anatomy["extensor_positions"]
        currents = flexor if anatomy["array"][j] == 0 else extensor
        distance2 = ((positions - anatomy["motor"][j]) ** 2).sum(axis=1)
        drive = anatomy["gain"][j] * (currents / (1 + distance2 / anatomy["spread"][j] ** 2)).sum()
        x = np.clip((drive - anatomy["threshold"][j]) / anatomy["span"][j], 0, 1)
        got = recruitment(*[anatomy[k] for k in ANATOMY[:6]], anatomy["flexor_positions"],
                          anatomy["extensor_positions"], flexor, extensor, j)
        assert got == pytest.approx(3 * x ** 2 - 2 * x ** 3, abs=1e-12)
    # on the paper's pads: below threshold nothing moves, then the fingers flex more with more
    # current, until every finger muscle saturates; beyond the preset the wrist flexors join
    # in, and a flexed wrist opens the fingers (tenodesis): more current is not always better
    params, profile = subject(1)
    anatomy = hand_anatomy(params)

    def on(current):
        return pad_currents(FLEXOR, profile["grasp"]["pads"], current)
    flexion = [posture(anatomy, flexor=on(current)).mean() for current in (1.0, 4.0, 7.0, 10.0)]
    assert flexion[0] == anatomy["rest"].mean() and np.all(np.diff(flexion[1:]) > 0)
    fingers = [recruitment(*[anatomy[k] for k in ANATOMY[:6]], anatomy["flexor_positions"],
                           anatomy["extensor_positions"], on(200.0), np.zeros(16), j) for j in range(8)]
    assert fingers == [1.0] * 8
    assert posture(anatomy, flexor=on(200.0)).mean() < max(posture(anatomy, flexor=on(c)).mean() for c in range(1, 40))


def test_neighbouring_pads_recruit_overlapping_muscles():
    for i in (1, 2, 3):
        anatomy = hand_anatomy(subject(i)[0])
        recruited = np.array([[recruitment(*[anatomy[k] for k in ANATOMY[:6]], anatomy["flexor_positions"],
                                           anatomy["extensor_positions"], np.eye(16)[pad] * 6.0, np.zeros(16), j)
                               for j in range(10)] for pad in range(16)])
        near, far = [], []
        for a in range(16):
            for b in range(a):
                apart = np.hypot(*(FLEXOR.positions[a] - FLEXOR.positions[b]))
                shared = np.minimum(recruited[a], recruited[b]).sum() > 0
                (near if apart == 1 else far if apart >= 3 else []).append(shared)
        assert np.mean(near) >= 0.6 and not any(far)


def hand(params, **extra):
    return {**{k: getattr(params, k) for k in ("seed", "grasp", "release")}, **extra}


def test_the_fingers_follow_with_the_first_order_lag_and_the_noise_is_seeded():
    params, profile = subject(2)
    on = pad_currents(FLEXOR, profile["grasp"]["pads"], profile["grasp"]["current"])
    inputs = {"flexor": np.tile(on, (120, 1)), "extensor": np.zeros((120, 16))}
    out = run_block("hand_model", hand(params, noise=0.0, time_constant=0.2), inputs, rate=RATE)
    rest, target = hand_anatomy(params)["rest"], np.tile(POSTURES["grasp"], 4)
    decay = np.exp(-1 / (RATE * 0.2))
    # φ(k) = φ* + (rest − φ*)·e^(−kT/τ): no feedthrough, the fingers move from the next sample
    lag = target + (rest - target) * decay ** np.arange(120)[:, None]
    assert np.allclose(out["angles"][:20], lag[:20], atol=0.05)
    assert np.allclose(out["angles"][-1], target, atol=0.5)
    noisy = run_block("hand_model", hand(params, noise=1.0, time_constant=0.2, noise_seed=4), inputs, rate=RATE)
    again = run_block("hand_model", hand(params, noise=1.0, time_constant=0.2, noise_seed=4), inputs, rate=RATE)
    other = run_block("hand_model", hand(params, noise=1.0, time_constant=0.2, noise_seed=5), inputs, rate=RATE)
    spread = (noisy["angles"] - out["angles"]).std()
    assert 0.9 < spread < 1.1
    assert noisy["angles"].tobytes() == again["angles"].tobytes() and not np.allclose(noisy["angles"], other["angles"])


def test_fatigue_builds_up_under_stimulation_and_recovers_at_rest():
    params, profile = subject(1)
    on = pad_currents(FLEXOR, profile["grasp"]["pads"], profile["grasp"]["current"])
    n = 2400                                           # 60 s stimulating, then 60 s at rest
    flexor = np.zeros((n, 16))
    flexor[:1200] = on
    tf, tr = 100.0, 20.0
    out = run_block("hand_model", hand(params, noise=0.0, fatigue_time=tf, recovery_time=tr, initial_fatigue=0.05),
                    {"flexor": flexor, "extensor": np.zeros((n, 16))}, rate=RATE)
    # the recursion of the docstring; activation(k) = R(k−1)·(1 − F(k−1)) gives R
    fatigue, dt = np.full(18, 0.05), 1 / RATE
    assert np.allclose(out["fatigue"][0], fatigue)
    for k in range(1, n):
        r = out["activation"][k] / (1 - fatigue)
        fatigue = fatigue + dt * (r * (1 - fatigue) / tf - (1 - r) * fatigue / tr)
        assert np.allclose(out["fatigue"][k], fatigue, rtol=1e-9, atol=1e-12)
    finger = slice(0, 8)                               # the flexor array's finger muscles
    assert out["fatigue"][1199, finger].min() > 0.1 and np.all(out["fatigue"][-1, finger] < 0.1 * out["fatigue"][1199, finger])
    flexion = out["angles"][:, 0::2].mean(axis=1)
    assert flexion[1199] < flexion[60] - 2.0           # the same stimulation flexes less after a minute


@pytest.mark.parametrize("extra, message", [
    ({"grasp": {"pads": ["A1", "E1"], "current": 10}}, "pad 'E1' is not on the array (4 × 4 pads, A1 … D4)"),
    ({"grasp": {"pads": ["A1", "A2"]}}, "expected {pads: [...], current: mA}"),
    ({"release": {"pads": ["E1", "E2"], "current": 40}}, "current 40 is not a stimulation amplitude"),
    ({"initial_fatigue": [0.1, 0.2]}, "2 values for 18 muscles"),
])
def test_bad_presets_are_refused(extra, message):
    graph = {"graph": "hand", "rate": RATE, "blocks": {
        "off": {"type": "constant", "value": [0.0] * 16},
        "hand": {"type": "hand_model", **extra}}, "wires": ["off -> hand.flexor", "off -> hand.extensor"]}
    with pytest.raises(UserError) as err:
        load_model(graph)
    assert message in err.value.render() and "block: hand" in err.value.render()
