"""stim_intensity_law: eq. 26 exactly at the paper's subject parameters (α = 0, 0.3, 1 included),
the effective range, constant pulse width and frequency, and NaN α never stimulating."""
import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block

FS, RATE = 2000.0, 20.0
SUBJECTS = {1: (14.0, 43.0), 2: (13.0, 43.0), 3: (17.0, 47.0)}     # paper section 5: k1, k2
ALPHAS = np.array([0.0, 0.01, 0.04, 0.05, 0.1, 0.2, 0.25, 0.29, 0.299, 0.3, 0.301, 0.31, 0.4,
                   0.44, 0.45, 0.5, 0.7, 0.9, 0.99, 1.0])


def eq26(alpha, k1, k2, lo=2.0, hi=15.0):
    """The paper's law, then the effective range: below lo → 0, above hi → hi."""
    fpl = np.where(alpha > 0.3, k1 * (alpha - 0.3), 0.0)
    edc = np.where(alpha < 0.3, k2 * alpha, 0.0)
    pa = np.stack([fpl, edc], axis=1)
    return np.where(pa < lo, 0.0, np.minimum(pa, hi))


def law(alpha_per_tick, **params):
    """Run the law at 20 Hz on α held for each tick at 2 kHz."""
    alpha = np.repeat(alpha_per_tick, int(FS / RATE))
    return run_block("stim_intensity_law", params, {"alpha": alpha}, rate=FS, block_rate=RATE)


@pytest.mark.parametrize("subject", [1, 2, 3])
def test_reproduces_eq26_at_the_papers_parameters(subject):
    k1, k2 = SUBJECTS[subject]
    out = law(ALPHAS, k1=k1, k2=k2)
    assert np.array_equal(out["current"], eq26(ALPHAS, k1, k2))
    edges = dict(zip(ALPHAS.tolist(), out["current"].tolist()))
    assert edges[0.0] == [0.0, 0.0] and edges[0.3] == [0.0, 0.0]          # neither channel at 0 and 0.3
    assert edges[1.0] == [k1 * (1.0 - 0.3), 0.0]                            # full grasp: 9.8, 9.1, 11.9 mA
    assert edges[0.29][1] == k2 * 0.29 and edges[0.29][0] == 0.0            # release just below 0.3
    assert np.all(out["pulse_width"] == 350.0) and np.all(out["frequency"] == 20.0)
    assert not out["invalid"].any() and np.all(out["nan_count"] == 0)


def test_effective_range_per_channel():
    out = law(ALPHAS, k1=30.0, k2=60.0, min_current=[3.0, 2.5], max_current=[12.0, 15.0],
              pulse_width=[300.0, 350.0])
    expected = np.stack([eq26(ALPHAS, 30.0, 60.0, 3.0, 12.0)[:, 0], eq26(ALPHAS, 30.0, 60.0, 2.5, 15.0)[:, 1]], 1)
    assert np.array_equal(out["current"], expected)
    assert out["current"][:, 0].max() == 12.0 and out["current"][:, 1].max() == 15.0
    assert np.all(out["pulse_width"] == [300.0, 350.0])


def test_nan_alpha_never_produces_a_command_and_is_counted():
    alpha = np.array([0.2, np.nan, 0.8, np.nan, np.inf, 0.29, np.nan])
    out = law(alpha, k1=14.0, k2=43.0)
    bad = ~np.isfinite(alpha)
    assert np.array_equal(out["invalid"], bad)
    assert np.array_equal(out["nan_count"], np.cumsum(bad))
    assert np.all(out["current"][bad] == 0.0)
    assert np.array_equal(out["current"][~bad], eq26(alpha[~bad], 14.0, 43.0))


def test_samples_alpha_at_its_own_ticks():
    alpha = np.linspace(0.0, 1.0, 2000)                       # changes every 2 kHz sample
    out = run_block("stim_intensity_law", {"k1": 14.0, "k2": 43.0}, {"alpha": alpha}, rate=FS, block_rate=RATE)
    assert np.array_equal(out["current"], eq26(alpha[::100], 14.0, 43.0))


def test_it_must_run_at_the_stimulation_rate():
    with pytest.raises(UserError) as info:
        load_model(block_graph("stim_intensity_law", {"k1": 14.0, "k2": 43.0}, {"alpha": np.zeros(10)}, rate=FS))
    assert "runs at 2000 Hz while stimulating at 20 Hz" in str(info.value)
    with pytest.raises(UserError) as info:
        load_model(block_graph("stim_intensity_law", {"k1": 14.0, "k2": 43.0, "min_current": 16.0},
                               {"alpha": np.zeros(10)}, rate=FS, block_rate=RATE))
    assert "minimum 16 mA is above the maximum 15 mA" in str(info.value)
