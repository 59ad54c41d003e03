"""Issue 16's goals for a multi-style character, checked style by style on a multi-style benchmark's evaluation.

Per commanded style with clips: no fall (none of its clip episodes, none per minute of RSI episodes under the
command), the reference classifier recognising at least 0.9 of its windows, a speed ratio within 15% of its
clip's, and switches into it recognised within 1 s (the 90th percentile of every switch into it). A data-free
style has no clip and no classifier class: no fall, and a speed along its commanded heading within 15% of the
target: along goals held straight ahead (``held_speed_ratio``, the counterpart of the clip episodes' held clip
goal, whose falls count as its clip episodes' do), or for evaluations before 2026-12-24 under the training goals
(``task_speed_ratio``, which turn).
Used by ``benchmarks/humanoid_multistyle.py`` (and ``quadruped_gaits.py``); on a saved evaluation::

    .venv/bin/python benchmarks/multistyle_goals.py runs/bench_quadruped_gaits/bench_eval.json
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

from ampkit.eval.latency_plot import into
from ampkit.eval.multistyle import nearest_rank

RECOGNISED, SPEED_TOL, LATENCY_S = 0.9, 0.15, 1.0
_EDGE = 1e-9  # 0.85 and 1.15 are both within 15% of 1 (1.0 - 0.85 is 0.15000000000000002 in floats)


def p90(v: list[float]) -> float:
    """The 90th percentile of latencies ``v`` (non-empty) by nearest rank: at least 90% of them are at most it.

    (Until 2026-12-25 the value at index ``int(0.9 * (len(v) - 1))`` of the sorted ones, which skipped the
    largest of up to ten and read finite with up to a tenth of the switches never recognised.)
    """
    return nearest_rank(v, 0.9)


def into_p90(latency: dict[str, list[float]], name: str) -> float | None:
    """90th percentile of the latencies of every switch into ``name`` (``"a->name"`` keys; None: no such switch)."""
    v = sorted(into(latency).get(name, []))
    return p90(v) if v else None


def data_free(row: dict[str, Any]) -> bool:
    """Whether a ``per_style`` row is a data-free style's: it has no clip, so no pose error (NaN)."""
    return not math.isfinite(row["pose_error_dtw"])


def style_goals(ev: dict[str, Any], s: int) -> dict[str, tuple[float | None, bool]]:
    """Style index ``s``'s measured value and whether it meets each goal (a ``bench_eval.json`` dict).

    Keys: ``clip_falls`` (the fall rate of its clip episodes; a data-free style: of its held-goal episodes, None
    for evaluations without them), ``rsi_falls`` (falls
    per minute of RSI episodes under the command), ``recognised`` (the confusion diagonal; None for a data-free
    style), ``speed`` (speed ratio to the clip; data-free: speed along the heading over the target),
    ``switch_p90`` (seconds; None: no switch into it is timed). A value None is no goal of that style. A data-free
    style's speed is ``held_speed_ratio`` where the evaluation has it, else ``task_speed_ratio``.
    """
    name, row = ev["style_names"][s], ev["per_style"][s]
    free = data_free(row)
    clip = row.get("held_fall_rate") if free else float(row["fall_rate"])  # data-free: its held-goal episodes
    speed = row.get("held_speed_ratio", row["task_speed_ratio"]) if free else row["speed_ratio"]
    p90 = into_p90(ev["switch_latency"], name)
    rec = None if free else float(ev["style_confusion"][s][s])
    return {
        "clip_falls": (clip, clip is None or clip == 0.0),
        "rsi_falls": (row["falls_per_minute"], row["falls_per_minute"] == 0.0),
        "recognised": (rec, rec is None or rec >= RECOGNISED),
        "speed": (speed, math.isfinite(speed) and abs(speed - 1.0) <= SPEED_TOL + _EDGE),
        "switch_p90": (p90, p90 is None or p90 <= LATENCY_S),
    }


GOAL_NAMES = {"clip_falls": "clip (data-free: held-goal) fall rate", "rsi_falls": "RSI falls per minute",
              "recognised": "recognised", "speed": "speed", "switch_p90": "switch-in p90 (s)"}  # fmt: skip


def counted(goals: dict[str, tuple[float | None, bool]]) -> list[bool]:
    """The verdicts of a style's goals (:func:`style_goals`) that are goals of that style (value not None)."""
    return [ok for value, ok in goals.values() if value is not None]


def _cell(value: float | None, ok: bool) -> str:
    return "-" if value is None else f"{value:.3g} {'met' if ok else '**not met**'}"


def goal_lines(ev: dict[str, Any]) -> list[str]:
    """Markdown: a row per style with each goal's value and verdict, and the count of goals met."""
    free = [r for r in ev["per_style"] if data_free(r)]
    held = ", goals held straight ahead" if free and all("held_speed_ratio" in r for r in free) else ""
    lines = [
        f"Issue 16's goals per commanded style (recognised ≥ {RECOGNISED}, speed ratio within "
        f"{SPEED_TOL:.0%} of 1 (data-free: speed along the heading over the target{held}), no falls (in its clip "
        f"episodes{' (data-free: its held-goal episodes)' if held else ''}, and per minute of RSI episodes under the "
        f"command), switches into it recognised within {LATENCY_S:g} s at the 90th percentile):\n",
        f"| style | clip{' (data-free: held-goal)' if held else ''} fall rate | RSI falls per minute | recognised "
        "| speed | switch-in p90 (s) | goals met |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    met = total = 0
    for s, name in enumerate(ev["style_names"]):
        g = style_goals(ev, s)
        verdicts = counted(g)
        met, total = met + sum(verdicts), total + len(verdicts)
        cells = " | ".join(_cell(*g[k]) for k in GOAL_NAMES)
        lines.append(f"| {name} | {cells} | {sum(verdicts)} of {len(verdicts)} |")
    return [*lines, f"\n{met} of {total} goals met.\n"]


def compare_lines(runs: list[tuple[str, dict[str, Any]]]) -> list[str]:
    """Markdown: each style's goals (rows) in each run (columns, by label), and each run's count of goals met.

    The runs must command the same styles (seeds or settings of one benchmark). A goal that is no goal of a
    style (a data-free style's recognition) has no row.
    """
    names = runs[0][1]["style_names"]
    if any(ev["style_names"] != names for _, ev in runs):
        raise ValueError(f"the runs command different styles: {[ev['style_names'] for _, ev in runs]}")
    goals = [[style_goals(ev, s) for s in range(len(names))] for _, ev in runs]
    lines = [f"| style | goal | {' | '.join(label for label, _ in runs)} |", "|---|---|" + "---:|" * len(runs)]
    for s, name in enumerate(names):
        for key, title in GOAL_NAMES.items():
            cells = [g[s][key] for g in goals]
            if all(value is None for value, _ in cells):
                continue
            lines.append(f"| {name} | {title} | {' | '.join(_cell(*c) for c in cells)} |")
    counts = []
    for g in goals:
        verdicts = [ok for row in g for ok in counted(row)]
        counts.append(f"{sum(verdicts)} of {len(verdicts)}")
    return [*lines, f"| all | goals met | {' | '.join(counts)} |"]


if __name__ == "__main__":
    if len(sys.argv) < 2:
        raise SystemExit("usage: multistyle_goals.py RUN/bench_eval.json [RUN2/bench_eval.json ...] (several: a "
                         "table of each goal in each run, labelled by run directory)")  # fmt: skip
    evs = [(Path(a).parent.name, json.loads(Path(a).read_text())) for a in sys.argv[1:]]
    print("\n".join(goal_lines(evs[0][1]) if len(evs) == 1 else compare_lines(evs)))
