"""The bench's paired ratio: median and spread of back-to-back pairs, order alternating."""

import pytest

from hybridsusp_mj.analysis.bench import paired_ratio


def test_paired_ratio_takes_the_median_of_back_to_back_pairs():
    calls = []
    speed = iter([1.0, 1.0, 3.0, 3.0, 2.0, 2.0, 1.5, 1.5, 9.0, 9.0])  # the machine's slowness per call

    def bare():
        calls.append("bare")
        return 5.0 * next(speed)

    def loaded():
        calls.append("loaded")
        return 6.0 * next(speed)

    out = paired_ratio(loaded, bare, pairs=5)
    # each pair sees the same slowness, so every ratio is 6/5 whatever the drift
    assert out["ratio_to_bare"] == pytest.approx(1.2) and out["ratio_min"] == pytest.approx(1.2)
    assert out["ratio_max"] == pytest.approx(1.2)
    assert calls == ["bare", "loaded", "loaded", "bare"] * 2 + ["bare", "loaded"]
    assert out["bare_step_us"] == pytest.approx(5.0 * 2.0) and out["step_us"] == pytest.approx(6.0 * 2.0)
    assert out["pairs"] == 5 and len(out["bare_samples_us"]) == 5


def test_paired_ratio_reports_the_spread():
    ratios = iter([1.0, 1.1, 1.2, 1.3, 3.0])
    out = paired_ratio(lambda: next(ratios), lambda: 1.0, pairs=5)
    assert (out["ratio_to_bare"], out["ratio_min"], out["ratio_max"]) == pytest.approx((1.2, 1.0, 3.0))
