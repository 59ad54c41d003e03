"""Falls per minute with the exact Poisson interval, against published Garwood (1936) table values."""

import pytest

from ampkit.eval.fall_rate import fall_rate_interval


@pytest.mark.parametrize(
    ("falls", "lower", "upper"),
    [(0, 0.0, 3.689), (1, 0.0253, 5.572), (2, 0.242, 7.225), (10, 4.795, 18.39)],  # 95% two-sided, per unit time
)
def test_the_interval_of_a_count_in_one_minute_is_the_tables(falls, lower, upper):
    rate, lo, hi = fall_rate_interval(falls, 1.0)
    assert rate == falls
    assert lo == pytest.approx(lower, abs=1e-3) and hi == pytest.approx(upper, abs=1e-2)


def test_more_minutes_narrow_it_in_proportion():
    # one fall in 16 envs x 150 steps at 30 Hz (1.33 env-minutes): 0.75 a minute, anything from 0.02 to 4.2
    rate, lo, hi = fall_rate_interval(1, 16 * 150 / 30 / 60)
    assert rate == pytest.approx(0.75) and lo == pytest.approx(0.0253 * 0.75, rel=1e-3)
    assert hi == pytest.approx(5.572 * 0.75, rel=1e-3)
    assert fall_rate_interval(0, 10.0)[2] == pytest.approx(0.3689, rel=1e-3)  # none in 10 min: below 0.37 a minute


def test_bad_input_is_refused():
    for args in ((-1, 1.0), (0, 0.0), (1, 1.0, 1.0)):
        with pytest.raises(ValueError, match="falls="):
            fall_rate_interval(*args)
