"""Falls per minute with an exact (Garwood) Poisson interval: how much a count of falls over some minutes says.

An evaluation that sees no fall in 1.3 env-minutes allows a true rate of up to 2.8 falls a minute; one that sees
one fall there cannot tell 0.02 from 4 a minute. The interval says so beside the rate.
"""

from __future__ import annotations

from scipy.stats import chi2


def fall_rate_interval(falls: int, minutes: float, confidence: float = 0.95) -> tuple[float, float, float]:
    """``(rate, lower, upper)`` falls per minute from ``falls`` seen in ``minutes`` of motion (all envs summed).

    The bounds are the exact two-sided Poisson (Garwood) interval: ``chi2.ppf(a / 2, 2 k) / 2 T`` and
    ``chi2.ppf(1 - a / 2, 2 k + 2) / 2 T`` for ``k`` falls in ``T`` minutes, ``a = 1 - confidence``; the lower
    bound is 0 for no falls.

    Args:
        falls: the count of falls (>= 0).
        minutes: env-minutes watched (> 0): envs x steps x control period / 60.
        confidence: the interval's coverage, in (0, 1).
    """
    if falls < 0 or not minutes > 0 or not 0.0 < confidence < 1.0:
        raise ValueError(f"falls={falls} (>= 0), minutes={minutes} (> 0), confidence={confidence} (in (0, 1))")
    a = 1.0 - confidence
    lower = float(chi2.ppf(a / 2, 2 * falls)) / (2 * minutes) if falls else 0.0
    upper = float(chi2.ppf(1 - a / 2, 2 * falls + 2)) / (2 * minutes)
    return falls / minutes, lower, upper
