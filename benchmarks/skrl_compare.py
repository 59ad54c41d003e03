"""ampkit's trainer against skrl 2.1.1's AMP agent on ``humanoid-imitate``, the same wall-clock budget each.

Each run trains one trainer from scratch for ``--minutes`` in a fresh Python process of its own
(``--worker NAME``), so neither inherits the other's allocator, thread pools or caches: run in one
process, ampkit measured 44% slower after skrl than before it, and the 1.23 of an ampkit-first run
fell to 0.79 with skrl first. ``--repeats R`` runs R rounds of every trainer, the order reversed in
every other round (ampkit, skrl, then skrl, ampkit, ...), so an even R puts each trainer at each end
equally often. ``--baseline-rev REV`` adds a third trainer: ampkit's own ``Trainer`` as it was at git
revision ``REV`` (checked out in a temporary worktree and put first on ``PYTHONPATH``), on that
revision's recipe; the throughput goal of issue 14 is against the trainer of its filing (``55dada0``).
``--trainers ranks`` is ampkit's ``Trainer`` on 2 torchrun ranks with the recipe's 256 envs split 128 a
rank, one MuJoCo thread and one update thread each: the same PPO and discriminator updates as one
process (gradients averaged over the ranks' half-minibatches, normalisers merged exactly), with the
environment's own work, the policy's passes and the updates on both cores, not only the physics.
The table has every run, each trainer's mean and spread of env-steps/s, the ratios of the means, and
the mean env-steps/s by position in a round, which shows whether any order effect is left. What each
run measures, the settings given to skrl and where skrl's agent cannot match ampkit are in
``benchmarks/compare_runners.py``.

    pip install --no-deps skrl==2.1.1   # benchmark only, not a dependency of ampkit
    .venv/bin/python benchmarks/skrl_compare.py --minutes 5 --repeats 2 --out benchmarks/RESULTS.md

A markdown section is appended to ``--out``; ``--json PATH`` also writes the numbers as JSON.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from machine import append_section, command_line, lscpu_model, uptime  # benchmarks/machine.py (the script's directory)

TRAINERS = ("ampkit", "skrl", "baseline", "ranks")
LEADERS = ("ranks", "ampkit")
"""The trainers whose ratios to the others :func:`summarise` gives (each to those after it, and to the rest)."""
REPO = Path(__file__).resolve().parent.parent
RANKS = 2
"""Ranks of the ``ranks`` trainer (``compare_runners.run_ampkit_ranks``: the recipe's envs split between them)."""


def schedule(trainers: list[str], repeats: int) -> list[tuple[int, str]]:
    """``(round, trainer)`` in run order: round ``k`` runs ``trainers`` forwards for even ``k``, backwards for odd."""
    return [(k, name) for k in range(repeats) for name in (trainers if k % 2 == 0 else trainers[::-1])]


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-trainer mean and spread of env-steps/s, ampkit's ratios to the others, means by position in a round.

    ``runs``: dicts with ``trainer``, ``position`` (0 for the first run of its round) and ``env_steps_per_s``.
    The spread is the sample standard deviation (0 for a single run); ``ratios["L/NAME"]`` is the mean of
    each of :data:`LEADERS` that ran over NAME's, for every other trainer that ran except a leader before
    it (``ranks/ampkit`` but not ``ampkit/ranks``; empty without a leader);
    ``by_position["NAME|P"]`` the mean of NAME's runs at position P.
    """
    out: dict[str, Any] = {"trainers": {}, "by_position": {}, "ratios": {}}
    for name in dict.fromkeys(r["trainer"] for r in runs):
        mine = [r for r in runs if r["trainer"] == name]
        rates = [r["env_steps_per_s"] for r in mine]
        sd = statistics.stdev(rates) if len(rates) > 1 else 0.0
        out["trainers"][name] = {"runs": len(rates), "mean": statistics.fmean(rates), "sd": sd}
        for pos in sorted({r["position"] for r in mine}):
            at = [r["env_steps_per_s"] for r in mine if r["position"] == pos]
            out["by_position"][f"{name}|{pos}"] = statistics.fmean(at)
    t = out["trainers"]
    leaders = [x for x in LEADERS if x in t]
    for i, a in enumerate(leaders):
        out["ratios"].update({f"{a}/{n}": t[a]["mean"] / v["mean"] for n, v in t.items() if n not in leaders[: i + 1]})
    return out


def fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def label(name: str, baseline_rev: str | None) -> str:
    """The table's name of a trainer."""
    from compare_runners import NAMES

    return f"ampkit Trainer at {baseline_rev}" if name == "baseline" else NAMES[name]


def report(
    args: argparse.Namespace, meta: dict[str, Any], runs: list[dict[str, Any]], summary: dict[str, Any]
) -> list[str]:
    """The lines of the markdown section appended to ``--out``."""
    from compare_runners import ENV, SKRL_VERSION

    s, rev = meta["settings"], args.baseline_rev
    positions = range(len(args.trainers))
    lines = [
        f"\n## ampkit vs skrl {SKRL_VERSION} AMP on {ENV}, {args.minutes:g} min of training each, "
        f"{args.repeats} round(s), each run in its own process ({meta['date']})\n",
        f"Command: `{meta['command']}`  ",
        f"Machine: {meta['cpu']}, {os.cpu_count()} cores; `uptime` before: {meta['uptime_before']}; "
        f"after: {meta['uptime_after']}  ",
        f"Each run from scratch in a fresh process, the order reversed in every other round; the recipe's "
        f"settings ({s['num_envs']} envs x {s['rollout_steps']} steps, {s['hidden']} networks, {s['epochs']} "
        f"epochs x {s['minibatches']} minibatches, lr {s['lr']:g}, torch threads {s['threads']}, physics "
        f"threads {s['physics_threads']}); skrl's settings and where they differ are in the docstring of "
        "`benchmarks/compare_runners.py`"
        + (f"; the baseline is `Trainer.iterate()` of git revision {rev} on its own recipe" if rev else "")
        + ". Setup (env, networks, reference data) is not in the training time; each stops at the first "
        "iteration boundary after the budget.\n",
        "| run | round | trainer | setup s | train s | iterations | env steps | env-steps/s | mean episode "
        "length, last iteration | mean of the last 10 iterations | load (1 min) before -> after |",
        "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for i, r in enumerate(runs):
        lines.append(
            f"| {i + 1} | {r['round'] + 1} | {label(r['trainer'], rev)} | {r['setup_s']:.1f} | {r['train_s']:.1f} | "
            f"{r['iterations']} | {r['env_steps']:,} | {r['env_steps_per_s']:.0f} | "
            f"{fmt(r['episode_length_last_iteration'], '.1f')} | "
            f"{fmt(r['episode_length_last_10_iterations'], '.1f')} | {r['load1_before']:.2f} -> "
            f"{r['load1_after']:.2f} |"
        )
    head = " | ".join(f"position {p + 1} in its round" for p in positions)
    lines += ["", f"| trainer | runs | env-steps/s, mean | sd | {head} |"]
    lines.append("|---|---:|---:|---:|" + "---:|" * len(positions))
    for name, t in summary["trainers"].items():
        pos = " | ".join(fmt(summary["by_position"].get(f"{name}|{p}"), ".0f") for p in positions)
        lines.append(f"| {label(name, rev)} | {t['runs']} | {t['mean']:.0f} | {t['sd']:.0f} | {pos} |")
    for key, ratio in summary["ratios"].items():
        mine, other = (label(n, rev) for n in key.split("/", 1))
        lines.append(f"\nRatio of the mean env-steps/s, {mine} / {other}: **{ratio:.2f}**")
    return lines


def worker(args: argparse.Namespace) -> None:
    """One trainer's run in this process; its numbers go to ``--json``."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from ampkit.train.recipes import make_config
    from compare_runners import ENV, RUNNERS

    cfg = make_config(ENV, seed=args.seed)
    columns = (TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(), TextColumn("{task.fields[info]}"))
    quiet = os.environ.get("RANK", "0") != "0"  # "ranks": rank 0 alone shows its bar and writes the numbers
    with Progress(*columns, disable=quiet) as bar:
        result = RUNNERS["ampkit" if args.worker == "baseline" else args.worker](cfg, args.minutes * 60.0, bar)
    if not quiet:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    if args.worker == "ranks":
        from ampkit.train.distributed import exit_rank

        exit_rank(0)  # past gloo's teardown at exit (see exit_rank)


def settings(seed: int) -> dict[str, Any]:
    """The recipe's sizes that the report names."""
    from ampkit.train.recipes import make_config
    from compare_runners import ENV, physics_threads

    cfg = make_config(ENV, seed=seed)
    p = cfg.ppo
    return {
        "num_envs": cfg.num_envs,
        "rollout_steps": cfg.rollout_steps,
        "hidden": list(p.actor_hidden),
        "epochs": p.epochs,
        "minibatches": p.minibatches,
        "lr": p.learning_rate,
        "threads": cfg.threads,
        "physics_threads": physics_threads(cfg),
    }


def baseline_tree(rev: str, tmp: Path) -> Path:
    """A detached git worktree of ``rev`` under ``tmp`` (removed again by :func:`main`); its ``src`` folder."""
    where = tmp / "baseline"
    subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", "-q", str(where), rev], check=True)
    return where / "src"


def run_one(args: argparse.Namespace, name: str, path: Path, baseline_src: Path | None) -> dict[str, Any]:
    """Run one trainer's worker process; its numbers."""
    env = dict(os.environ)
    if name == "baseline":
        assert baseline_src is not None
        env["PYTHONPATH"] = os.pathsep.join([str(baseline_src), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    ranks = ["-m", "torch.distributed.run", "--standalone", f"--nproc-per-node={RANKS}"] if name == "ranks" else []
    cmd = [sys.executable, *ranks, __file__, "--worker", name, "--minutes", str(args.minutes), "--seed", str(args.seed)]
    subprocess.run([*cmd, "--json", str(path)], check=True, env=env)
    result: dict[str, Any] = json.loads(path.read_text())
    return result


def main() -> None:
    """Run the schedule, one process per run; print the table and append it to ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=5.0, help="training wall-clock budget per run")
    ap.add_argument("--trainers", nargs="+", default=["ampkit", "skrl"], choices=TRAINERS)
    ap.add_argument("--repeats", type=int, default=2, help="rounds of runs, the order reversed in every other one")
    ap.add_argument("--baseline-rev", default=None, help="git revision of the 'baseline' trainer (e.g. 55dada0)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="benchmarks/RESULTS.md")
    ap.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    ap.add_argument("--worker", choices=TRAINERS, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return worker(args)
    if args.repeats < 1:
        ap.error(f"--repeats must be at least 1 (got {args.repeats})")
    if ("baseline" in args.trainers) != (args.baseline_rev is not None):
        ap.error("--trainers baseline and --baseline-rev REV go together (e.g. --baseline-rev 55dada0)")
    meta: dict[str, Any] = {
        "command": command_line(),
        "cpu": lscpu_model(),
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "uptime_before": uptime(),
        "minutes": args.minutes,
        "settings": settings(args.seed),
    }
    runs: list[dict[str, Any]] = []
    plan = schedule(args.trainers, args.repeats)
    with tempfile.TemporaryDirectory() as tmp:
        src = baseline_tree(args.baseline_rev, Path(tmp)) if args.baseline_rev else None
        try:
            for i, (rnd, name) in enumerate(plan):
                print(f"run {i + 1}/{len(plan)}: {name} (round {rnd + 1})", flush=True)
                position = sum(1 for r in runs if r["round"] == rnd)
                result = run_one(args, name, Path(tmp) / f"run{i}.json", src)
                runs.append({"round": rnd, "position": position, "trainer": name, **result})
        finally:
            if src is not None:
                subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(src.parent)], check=False)
    meta["uptime_after"] = uptime()
    summary = summarise(runs)
    append_section(report(args, meta, runs, summary), args.out)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({**meta, "runs": runs, "summary": summary}, indent=2) + "\n")


if __name__ == "__main__":
    main()
