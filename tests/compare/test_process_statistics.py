"""The sampling scheme simulated: processes x repeats with 10-15% spread between processes, so the intervals and
tests of compare.stats are judged on data whose truth is known (each process draws its own level around a true
time, lognormal, each repeat its own noise with occasional slow spikes). The stated 95% must cover the truth
about 95% of the time, identical cases must be called different at most alpha of the time, and a weaker scheme
(3 processes, a nested bootstrap) is shown to fall short, so the check can fail. The simulations run many
cases at once through the same functions the report calls (their ``axis`` form).
"""
from __future__ import annotations

import numpy as np
import pytest

from compare import stats

TRUTH = 0.030  # seconds: the geometric mean of the process levels
# Allowed distance of a simulated rate from its nominal level: 3 standard errors of a
# proportion near 0.95 over TRIALS trials (0.007 at 10,000), rounded up.
TRIALS, SLACK = 10_000, 0.01


def simulate(rng, trials, processes, repeats, between, within=0.05, spike_rate=0.1):
    """``trials`` cases of ``processes`` x ``repeats`` times: per-process levels, per-repeat noise, spikes."""
    levels = TRUTH * np.exp(rng.normal(0, between, (trials, processes, 1)))
    noise = np.exp(rng.normal(0, within, (trials, processes, repeats)))
    spikes = 1 + (rng.random(noise.shape) < spike_rate) * rng.exponential(0.3, noise.shape)  # a slow repeat now and then
    return levels * noise * spikes


def medians(times):
    return np.median(times, axis=-1)


@pytest.mark.parametrize("between, repeats", [(0.10, 2), (0.15, 2), (0.10, 3), (0.15, 3)])
def test_the_stated_interval_covers_95_percent(between, repeats):
    rng = np.random.default_rng(7)
    _, low, high = stats.log_t_interval(medians(simulate(rng, TRIALS, 10, repeats, between)), 0.95)
    # The truth of the scheme: the geometric mean of the process medians' distribution (spikes shift it).
    truth = np.exp(np.log(medians(simulate(rng, 200_000 // 10, 10, repeats, between))).mean())
    coverage = np.mean((low <= truth) & (truth <= high))
    assert abs(coverage - 0.95) <= SLACK, coverage


def test_center_interval_is_the_t_interval_of_one_case():
    rng = np.random.default_rng(1)
    case = simulate(rng, 1, 10, 2, 0.12)[0]
    found = stats.center_interval(list(case))
    center, low, high = stats.log_t_interval(medians(case))
    assert found["ci"] == [pytest.approx(low), pytest.approx(high)] and found["center"] == pytest.approx(center)
    assert found["processes"] == 10 and 0.03 < found["between_cv"] < 0.3


def test_the_old_scheme_falls_short():
    """3 processes x 2 repeats with the nested percentile bootstrap: the coverage the issue found (~82%)."""
    rng = np.random.default_rng(7)
    cases = simulate(rng, 100, 3, 2, 0.12)
    truth = np.exp(np.log(medians(simulate(rng, 20_000, 3, 2, 0.12))).mean())
    covered = [low <= truth <= high for low, high in (stats.bootstrap_median_ci(list(c), resamples=100) for c in cases)]
    assert np.mean(covered) < 0.90, np.mean(covered)


def test_identical_cases_are_rarely_called_different_and_holm_keeps_the_family():
    rng = np.random.default_rng(11)
    a, b = (medians(simulate(rng, TRIALS, 10, 2, 0.12)) for _ in range(2))
    p = stats.two_samples(a, b, margin=0.10)["p_difference"]
    assert np.mean(p <= 0.05) <= 0.05 + SLACK
    # Families of 100 identical comparisons: Holm lets any be called different in at most 1 family in 20.
    families = p.reshape(-1, 100)
    assert np.mean([np.any(stats.holm(f) <= 0.05) for f in families]) <= 0.05 + 0.05


def test_a_real_difference_is_found_with_its_effect_size():
    rng = np.random.default_rng(3)
    fast, slow = simulate(rng, 1, 10, 2, 0.10)[0], 1.3 * simulate(rng, 1, 10, 2, 0.10)[0]
    found = stats.two_cases(list(fast), list(slow), margin=0.10)
    assert found["p_difference"] < 0.05  # 30% apart: beyond the 10% margin, decided
    assert found["ratio_ci"][0] < 1 / 1.3 < found["ratio_ci"][1] < 1
    assert stats.decide(found["p_difference"], found["p_equivalence"], found["ratio"], 0.05) == stats.FASTER


def test_equivalence_needs_evidence_not_noise():
    """TOST: identical tight cases are equivalent within 10%; noisy ones stay not decided (noise is no support)."""
    rng = np.random.default_rng(5)
    tight = stats.two_samples(*(medians(simulate(rng, 200, 10, 2, 0.03, within=0.02, spike_rate=0)) for _ in range(2)), margin=0.10)
    assert np.mean(tight["p_equivalence"] <= 0.05) > 0.9
    noisy = stats.two_samples(*(medians(simulate(rng, 200, 10, 2, 0.4)) for _ in range(2)), margin=0.10)
    assert np.mean(noisy["p_equivalence"] <= 0.05) < 0.05 + 0.03
    assert stats.decide(1.0, 0.5, 1.0, 0.05) == stats.NOT_DECIDED
    few = stats.two_cases([[1.0]], [[1.0]], margin=0.10)
    assert few["p_difference"] == few["p_equivalence"] == 1.0


def test_holm_against_a_worked_example():
    # sorted p 0.005, 0.01, 0.03, 0.04 over m = 4: 4 x 0.005, 3 x 0.01, max(2 x 0.03, 0.03), max(0.04, 0.06)
    np.testing.assert_allclose(stats.holm([0.01, 0.04, 0.03, 0.005]), [0.03, 0.06, 0.06, 0.02])


def test_a_paired_ratio_says_when_its_interval_covers_one():
    """Made-up pairs: a process-wide swing that pairing cancels, a ratio that is only noise, and a clear one."""
    swing = np.array([1.0, 1.3, 0.8, 1.1, 0.9])  # each process's own speed, shared by both of its cells
    light = 0.070 * swing
    noise = np.array([1.02, 0.97, 1.01, 0.99, 1.01])
    same = stats.paired_ratio(light * noise, light)
    assert same["covers_one"] is True and same["ci"][0] < 1 < same["ci"][1] and same["processes"] == 5
    dearer = stats.paired_ratio(1.25 * light * noise, light)
    assert dearer["covers_one"] is False and 1.2 < dearer["ci"][0] < 1.25 < dearer["ci"][1] < 1.3
    # Unpaired, the swing would swamp the same 25%: the interval of the two cases apart straddles it widely.
    apart = stats.two_cases([[v] for v in 1.25 * light * noise], [[v] for v in light], margin=0.10)
    assert apart["ratio_ci"][1] - apart["ratio_ci"][0] > 4 * (dearer["ci"][1] - dearer["ci"][0])
    one = stats.paired_ratio([0.08], [0.07])
    assert one["covers_one"] is None and np.isnan(one["ci"]).all() and one["ratio"] == pytest.approx(8 / 7)
    with pytest.raises(ValueError, match="paired"):
        stats.paired_ratio([1.0, 2.0], [1.0])


def test_a_lead_inside_the_margin_is_never_called_faster_one_beyond_it_is():
    """The difference test is against the margin band, not against 1: a real 5% lead that a machine's state can
    reverse is not decided; the same tight processes 25% apart are."""
    rng = np.random.default_rng(13)
    base = medians(simulate(rng, TRIALS, 10, 2, 0.03, within=0.02, spike_rate=0))
    other = medians(simulate(rng, TRIALS, 10, 2, 0.03, within=0.02, spike_rate=0))
    inside = stats.two_samples(0.95 * base, other, margin=0.10)["p_difference"]
    assert np.mean(inside <= 0.05) <= 0.05 + SLACK  # 5% faster, tightly measured: still not a finding
    beyond = stats.two_samples(0.75 * base, other, margin=0.10)
    assert np.mean(beyond["p_difference"] <= 0.05) > 0.95 and np.all(beyond["ratio"] < 1)


def test_pairing_by_round_cancels_a_drift_both_cases_share():
    """Two cases measured once per round, the machine 40% slower in one round for both: the paired test on the
    rounds' ratios sees the 1.5x lead through the drift; a lead inside the margin stays undecided; and a 1.5x lead
    that is pure noise (independent 30% scatter) is rarely called at all."""
    rng = np.random.default_rng(7)
    drift = np.ones(10)
    drift[4] = 1.4
    faster, slower, inside, noise = [], [], [], []
    for _ in range(400):
        b = 0.1 * drift * np.exp(0.03 * rng.standard_normal(10))
        a = b / 1.5 * np.exp(0.03 * rng.standard_normal(10))
        found = stats.paired_difference(a, b, margin=0.10)
        faster.append(found["p_difference"] <= 0.05 and found["ratio"] < 1)
        slower.append(stats.paired_difference(b, a, margin=0.10)["ratio"] > 1)
        inside.append(stats.paired_difference(0.95 * b * np.exp(0.01 * rng.standard_normal(10)), b,
                                              margin=0.10)["p_difference"] <= 0.05)
        noise.append(stats.paired_difference(np.exp(0.3 * rng.standard_normal(10)),
                                             np.exp(0.3 * rng.standard_normal(10)), margin=0.10)["p_difference"] <= 0.05)
    assert np.mean(faster) > 0.99 and all(slower)
    assert np.mean(inside) <= 0.05 + SLACK
    assert np.mean(noise) <= 0.05 + SLACK
    # Unpaired, the same drift widens the interval: the paired one is the tighter.
    b = 0.1 * drift * np.exp(0.03 * rng.standard_normal(10))
    a = b / 1.5 * np.exp(0.03 * rng.standard_normal(10))
    paired = stats.paired_difference(a, b, margin=0.10)["ratio_ci"]
    unpaired = stats.two_samples(a, b, margin=0.10)["ratio_ci"]
    assert paired[1] / paired[0] < unpaired[1] / unpaired[0]


def test_pairs_that_do_not_vary_or_are_too_few_decide_nothing():
    assert stats.paired_difference([1.0, 2.0], [2.0, 4.0], margin=0.1)["p_difference"] == 1.0  # ratios all 0.5
    assert stats.paired_difference([1.0], [2.0], margin=0.1)["p_difference"] == 1.0
