"""Reading a training run's per-iteration statistics (the dicts ``Trainer.iterate`` returns)."""

import numpy as np


def mean_of(key: str, rows: list[dict[str, float]]) -> float:
    """Mean of ``key`` over the iteration statistics ``rows`` that have it (AssertionError if none has)."""
    vals = [r[key] for r in rows if key in r]
    assert vals, f"no {key} in {len(rows)} iterations"
    return float(np.mean(vals))
