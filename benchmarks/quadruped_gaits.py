"""Train ``quadruped-gaits`` (the Laikago: pace, trot and a data-free style, heading task) for a wall-clock budget.

The same benchmark as ``benchmarks/humanoid_multistyle.py`` (style confusion of an independent classifier,
style-distance matrix, per-style pose error, speed ratio and falls, switch latencies, fraction of the
physics limit; ``--sweep`` for the style-weight sweep) on the quadruped's gaits from motion_imitation's dog
clips. Usage::

    .venv/bin/python benchmarks/quadruped_gaits.py --minutes 120 --run-dir runs/bench_quadruped_gaits
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from humanoid_multistyle import main  # noqa: E402

if __name__ == "__main__":
    main("quadruped-gaits", __doc__)
