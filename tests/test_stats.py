import math

import pytest

from mt3.errors import ConfigError
from mt3.eval.stats import two_proportion_z_test, wilson_interval


def test_wilson_matches_textbook_value():
    # 8/10 at 95%: the Wilson interval is [0.490, 0.943] (Newcombe 1998, method 3).
    ci = wilson_interval(8, 10)
    assert ci.low == pytest.approx(0.4902, abs=1e-3)
    assert ci.high == pytest.approx(0.9433, abs=1e-3)
    assert ci.rate == 0.8


def test_wilson_is_bounded_at_extremes():
    zero, full = wilson_interval(0, 20), wilson_interval(20, 20)
    assert zero.low == 0.0 and 0 < zero.high < 0.2
    assert full.high == 1.0 and 0.8 < full.low < 1.0


def test_wilson_narrows_with_more_samples():
    assert (wilson_interval(50, 100).high - wilson_interval(50, 100).low) < (
        wilson_interval(5, 10).high - wilson_interval(5, 10).low
    )


def test_z_test_known_value():
    # 45/50 vs 30/50: pooled p = 0.75, se = sqrt(.75*.25*(2/50)) = 0.0866, z = 0.3/0.0866 = 3.464
    z, p = two_proportion_z_test(45, 50, 30, 50)
    assert z == pytest.approx(3.4641, abs=1e-3)
    assert p == pytest.approx(math.erfc(3.4641 / math.sqrt(2)), rel=1e-3)


def test_z_test_equal_rates_is_not_significant():
    z, p = two_proportion_z_test(10, 20, 10, 20)
    assert z == 0 and p == 1


def test_bad_counts_raise():
    with pytest.raises(ConfigError):
        wilson_interval(5, 3)
