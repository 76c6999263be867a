"""The EMG intent chain on real surface EMG (issue 11, part 5): with the shipped settings, one
grasp and one release per contraction, in the recordings and in slow trapezoid force ramps built
from them; counted on the chain's own outputs.

Recordings, read in place from ../shared/data (skipped when absent):
- bsnb_emg_bursts.h5: 9 cyclic biceps contractions, 1 kHz, OpenSignals (MIT); the chain's
  emg_source reads it and resamples it to its 2 kHz.
- kim2021_scs_emg.mat: EMG under periodic spinal-cord stimulation (a 60 Hz artifact, which the
  chain's 20 Hz comb cancels), one voluntary burst at 4.6–9.8 s, 2 kHz (GPL-3.0: never copied
  into the project; written to a temporary .npz for the file backend).
Each recording calibrates its own copy of subject 1's profile (rehabflow calibrate --noise with
a rest and a maximum range of the recording: EMG_0, EMG_Max and ν), as a subject is calibrated;
the chain's threshold settings are the shipped ones. The ramps (tests/emg/trapezoid_ramps.py)
cross-fade the recording's rest and contraction samples by a trapezoid: 3 s rest, 5 or 10 s up,
3 s hold at 0.6 or 1 (α ≈ m), as long down, 3 s rest.
"""
import shutil
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from blocks.emg.emg_files import read_recording
from pipeline.calibration import calibrate
from pipeline.graph import load_graph
from pipeline.runtime import Session
from pipeline.validation import validate
from tests.emg.trapezoid_ramps import crossfade_join, ramp_signal, trapezoid

ROOT = Path(__file__).resolve().parents[2]
SHARED_DATA = ROOT.parent / "shared" / "data"          # ../shared/data, beside the project
BSNB, KIM = SHARED_DATA / "bsnb_emg_bursts.h5", SHARED_DATA / "kim2021_scs_emg.mat"
GRAPH = ROOT / "graphs" / "emg_intent.yaml"
FS = 2000.0                                             # the chain's rate
EVENTS = ["chain.threshold.grasp_onset", "chain.threshold.release_onset"]

# bsnb: seconds of a quiet stretch, of each contraction (envelope above 15 µV) and of each
# contraction's core (above half its peak: the ramps' contraction samples)
BSNB_REST = (2.8, 4.3)
BSNB_CONTRACTIONS = [(1.34, 2.49), (4.51, 5.77), (7.83, 9.26), (11.59, 12.69), (14.47, 15.69),
                     (17.27, 18.53), (20.27, 21.61), (23.26, 24.76), (26.33, 27.80)]
BSNB_CORES = [(1.65, 2.34), (4.77, 5.61), (7.93, 8.99), (11.78, 12.56), (14.63, 15.58),
              (17.60, 18.25), (20.53, 21.42), (23.52, 24.60), (26.83, 27.62)]
# kim: the rest (artifact only at first) and the voluntary burst
KIM_REST, KIM_BURST = (0.0, 4.4), (5.0, 9.5)
# calibration ranges, s: a rest stretch, the strongest contraction; settling time of the envelope
CALIBRATION = {"bsnb": (BSNB_REST, (23.52, 24.60), 0.25), "kim": (KIM_REST, KIM_BURST, 1.0)}
RAMPS = [(ramp, peak) for ramp in (5.0, 10.0) for peak in (0.6, 1.0)]
FADE = 0.5                                              # s, cross-fade where a segment repeats

pytestmark = pytest.mark.skipif(not (BSNB.is_file() and KIM.is_file()),
                                reason="the real recordings are not in ../shared/data next to the project")


def cut(x, fs, span):
    """The samples of x (at fs) from span[0] to span[1] seconds."""
    return x[int(round(span[0] * fs)):int(round(span[1] * fs))]


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """{name: (file the chain reads, samples in volts, their rate)}."""
    from scipy.io import loadmat       # here: only these tests read MATLAB files
    folder = tmp_path_factory.mktemp("real_emg")
    mat = loadmat(KIM)
    kim, kim_fs = mat["emg"].ravel().astype(float), float(mat["Fs"].ravel()[0])
    np.savez(folder / "kim.npz", signal=kim, fs=kim_fs)
    bsnb, bsnb_fs = read_recording(str(BSNB), channel=1)
    return {"bsnb": (BSNB, bsnb[:, 0], bsnb_fs), "kim": (folder / "kim.npz", kim, kim_fs)}


@pytest.fixture(scope="module")
def profiles(recordings, tmp_path_factory):
    """{name: (profile calibrated from the recording, the calibration)}."""
    folder = tmp_path_factory.mktemp("profiles")
    out = {}
    for name, (rest, top, settle) in CALIBRATION.items():
        profile = folder / f"{name}.yaml"
        shutil.copy(ROOT / "graphs" / "subjects" / "subject1.yaml", profile)
        file = recordings[name][0]
        result = calibrate(GRAPH, profile, rest=file, maximum=file, rest_range=rest, max_range=top,
                           settle=settle, resample=True, noise=True)
        out[name] = (profile, result)
    return out


def ramp_parts(name, recordings):
    """(rest samples, contraction samples, rate) of a recording, for its ramps."""
    _, x, fs = recordings[name]
    if name == "kim":
        return cut(x, fs, KIM_REST), cut(x, fs, KIM_BURST), fs
    cores = [cut(x, fs, span) - cut(x, fs, span).mean() for span in BSNB_CORES]
    rms = [np.sqrt(np.mean(core ** 2)) for core in cores]
    contraction = crossfade_join([core * (max(rms) / r) for core, r in zip(cores, rms)], int(0.1 * fs))
    rest = cut(x, fs, BSNB_REST)
    return rest - rest.mean(), contraction, fs


@pytest.fixture(scope="module")
def ramps(recordings, tmp_path_factory):
    """{(name, ramp s, peak): file}."""
    folder = tmp_path_factory.mktemp("ramps")
    out = {}
    for name in ("bsnb", "kim"):
        rest, contraction, fs = ramp_parts(name, recordings)
        for ramp, peak in RAMPS:
            x = ramp_signal(rest, contraction, trapezoid(fs, ramp, peak), int(FADE * fs))
            out[(name, ramp, peak)] = folder / f"{name}-{ramp:g}s-{peak:g}.npz"
            np.savez(out[(name, ramp, peak)], signal=x, fs=fs)
    return out


@lru_cache(maxsize=None)
def events(profile, recording, set_args=()):
    """(grasp onsets, release onsets) in seconds: graphs/emg_intent.yaml with the profile, its
    EMG read from the recording (emg_source's file backend, resampled to 2 kHz) until its end.
    Each run is made once per module (two tests count the same ramps)."""
    flat = load_graph(str(GRAPH), profile=str(profile), set_args=list(set_args))
    flat = flat.with_params("chain.emg_in.daq", "test", backend="file", file=str(recording), resample=True)
    signals = Session(validate(flat.without_inputs("chain.emg_in.daq")), taps=EVENTS).run(10 ** 8).signals
    return tuple(np.flatnonzero(signals[name]) / FS for name in EVENTS)


def one_per_contraction(grasps, releases, contractions):
    """Each contraction [start, end] has one grasp in it and one release after it, before the
    next contraction starts; nothing else happens."""
    starts = [start for start, _ in contractions] + [np.inf]
    assert len(grasps) == len(releases) == len(contractions), (grasps, releases)
    for (start, end), g, r, following in zip(contractions, grasps, releases, starts[1:]):
        assert start <= g <= end and g < r < following, (start, end, g, r)


def test_one_grasp_and_one_release_per_contraction_in_the_recordings(recordings, profiles):
    grasps, releases = events(profiles["bsnb"][0], recordings["bsnb"][0])
    print(f"\nbsnb: grasps at {np.round(grasps, 2)} s, releases at {np.round(releases, 2)} s")
    one_per_contraction(grasps, releases, BSNB_CONTRACTIONS)
    grasps, releases = events(profiles["kim"][0], recordings["kim"][0])
    print(f"kim: grasps at {np.round(grasps, 2)} s, releases at {np.round(releases, 2)} s")
    one_per_contraction(grasps, releases, [(4.4, 9.9)])


@pytest.mark.parametrize("name", ["bsnb", "kim"])
def test_one_grasp_and_one_release_per_slow_ramp(name, profiles, ramps):
    profile, calibration = profiles[name]
    for ramp, peak in RAMPS:
        grasps, releases = events(profile, ramps[(name, ramp, peak)])
        before = events(profile, ramps[(name, ramp, peak)], ("emg_noise=0",))       # the fixed band only
        print(f"\n{name} ramp {ramp:g} s to {peak:g}: {len(before[0])} grasps, {len(before[1])} releases "
              f"without the noise band; with it (ν = {calibration.emg_noise[0]:.3f}) grasp at "
              f"{np.round(grasps, 2)} s, release at {np.round(releases, 2)} s")
        hold = (3.0 + ramp, 6.0 + ramp)                   # the trapezoid's hold, s
        one_per_contraction(grasps, releases, [(3.0, hold[1])])
        assert releases[0] > hold[0]                       # not before the effort starts to fall


def test_without_the_noise_band_the_slow_ramps_chatter(profiles, ramps):
    """The problem the band solves, on the same chain and ramps."""
    counts = [len(events(profiles[name][0], ramps[(name, ramp, peak)], ("emg_noise=0",))[0])
              for name in ("bsnb", "kim") for ramp, peak in RAMPS if ramp == 10.0]
    assert min(counts) >= 2 and sum(counts) >= 12, counts


def test_the_noise_at_calibration_is_numpy_s_on_the_same_samples(recordings, profiles):
    """ν = sd(EMG_f) / (EMG_Max − EMG_0), EMG_f written with scipy: the recording resampled to
    2 kHz as emg_source does, the comb (eq. 16, N_s = 100), |·| and the 2nd-order 8 Hz low-pass,
    each phase cut from the recording and settled as calibration does."""
    from scipy.signal import butter, lfilter, resample_poly, sosfilt   # here: as in emg_source
    comb = np.zeros(101)
    comb[0], comb[100] = 1.0, -1.0
    for name, (rest, top, settle) in CALIBRATION.items():
        _, x, fs = recordings[name]
        envelope = []
        for span in (rest, top):
            phase = cut(x, fs, span)
            at_2k = resample_poly(phase, int(FS // fs), 1) if fs != FS else phase
            env = sosfilt(butter(2, 8.0, fs=FS, output="sos"), np.abs(lfilter(comb / np.sqrt(2), [1.0], at_2k)))
            envelope.append(env[int(settle * FS):])
        nu = envelope[1].std() / (envelope[1].mean() - envelope[0].mean())
        calibration = profiles[name][1]
        np.testing.assert_allclose(calibration.emg_noise, nu, rtol=1e-9)
        np.testing.assert_allclose(calibration.emg_rest, envelope[0].mean(), rtol=1e-9)
        print(f"{name}: ν = {nu:.4f} (EMG_0 {envelope[0].mean():.4g}, EMG_Max {envelope[1].mean():.4g})")
        assert 0.15 < nu < 1 / 3.5                     # real EMG: the band fits below the level
