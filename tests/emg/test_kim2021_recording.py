"""The chain on a real recording: surface EMG under periodic transcutaneous spinal-cord
stimulation (Kim et al. 2021, Front. Hum. Neurosci. 15:660583; GitHub mjkim0927/kim-frontiers-2021,
GPL-3.0, so read in place from the shared data folder and never copied into the project).

60 Hz artifact (and 120 Hz harmonic) over the whole record, artifact only for the first 2 s, one
voluntary burst at about 4.6–9.8 s, 2 kHz. A 20 Hz comb (N_s = 100) cancels a 60 Hz periodic
artifact too, since 60 Hz repeats every 100 samples."""
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import welch

from pipeline.testing import run_graph

ROOT = Path(__file__).resolve().parents[2]
SHARED_DATA = ROOT.parent / "shared" / "data"          # ../shared/data, beside the project
RECORDING = SHARED_DATA / "kim2021_scs_emg.mat"

pytestmark = pytest.mark.skipif(
    not RECORDING.is_file(), reason="kim2021_scs_emg.mat (GPL-3.0, not shipped) is not in "
                                    "../shared/data next to the project")


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    from scipy.io import loadmat
    mat = loadmat(RECORDING)
    fs = float(mat["Fs"].ravel()[0])
    emg = mat["emg"].ravel().astype(float)
    # through the file backend, from a temporary .npz outside the project
    path = tmp_path_factory.mktemp("kim2021") / "kim2021.npz"
    np.savez(path, signal=emg, fs=fs)
    g = {"graph": "kim2021", "rate": fs,
         "blocks": {"emg": {"type": "emg_source", "backend": "file", "file": str(path)},
                    "comb": {"type": "comb_filter", "period": 100},
                    "env": {"type": "emg_envelope", "cutoff": 4.0, "order": 2}},
         "wires": ["emg -> comb -> env.in"]}
    s = run_graph(g, 10 * len(emg))              # the file backend stops at its last sample
    assert len(s["emg.out"]) == len(emg) and np.array_equal(s["emg.out"], emg)
    return fs, emg, s["comb.out"], s["env.out"]


def band_power(x, fs, centres, half_width=2.0):
    f, p = welch(x, fs, nperseg=2000)
    return sum(p[(f >= c - half_width) & (f <= c + half_width)].sum() for c in centres)


def test_the_20_hz_comb_removes_the_60_hz_artifact(chain):
    fs, emg, comb, _ = chain
    artifact_only = slice(100, int(2 * fs))        # the first 2 s, after the comb's first N_s
    before = band_power(emg[artifact_only], fs, (60, 120, 180))
    after = band_power(comb[artifact_only], fs, (60, 120, 180))
    reduction = 10 * np.log10(before / after)
    print(f"60/120/180 Hz artifact band power, first 2 s: {reduction:.1f} dB lower after the comb")
    assert reduction >= 30.0


def test_the_envelope_rises_during_the_voluntary_burst(chain):
    fs, _, _, env = chain
    at = lambda a, b: env[int(a * fs):int(b * fs)].mean()
    rest_before, burst, rest_after = at(1.0, 4.4), at(5.0, 9.5), at(10.5, 14.0)
    print(f"envelope: {rest_before:.1f} before, {burst:.1f} during, {rest_after:.1f} after the burst")
    assert burst > 2.0 * rest_before and burst > 2.0 * rest_after
    onset = int(4.6 * fs)
    rising = env[onset - int(0.5 * fs):onset + int(1.0 * fs)]
    assert rising[-1] > 2.0 * rising[0]
