"""The hypothesis settings every fuzz test shares: derandomised, no database, no deadline."""

from hypothesis import HealthCheck, settings

FAST_EXAMPLES = 300
"""Inputs per reader in the default suite."""
SLOW_EXAMPLES = 10_000
"""Inputs per reader in the slow tests."""
_COMMON = dict(
    deadline=None,
    derandomize=True,
    database=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
)
FAST = settings(max_examples=FAST_EXAMPLES, **_COMMON)
SLOW = settings(max_examples=SLOW_EXAMPLES, **_COMMON)
