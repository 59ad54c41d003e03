"""Can the learning updates themselves get cheaper? One PPO and one discriminator step, eager and compiled (issue 14).

Issue 14's profile says 0.7 of the physics limit needs the work per iteration to shrink, most of it the learning
updates (about 965 of 3,358 core-ms an iteration on humanoid-imitate). This times the two steps those updates
repeat, at the recipe's sizes, in variants that change how the same arithmetic runs, not what it computes:

- PPO minibatch step (``ActorCritic.evaluate``, :func:`ampkit.rl.ppo.ppo_loss`, backward, gradient clipping,
  Adam), as :func:`ampkit.rl.ppo.ppo_update` takes it (``guarded_step``); then with the loss ``torch.compile``-d;
  then also with ``Adam(fused=True)`` and ``clip_grad_norm_(foreach=True)``.
- Discriminator step (:func:`ampkit.adversarial.objective.discriminator_objective` with the recipe's loss and
  penalties; its gradient penalty needs a double backward, which a compiled graph does not support), as the prior
  takes it; then with ``Adam(fused=True)``;
  then with the penalty's input gradient written out for the ReLU MLP (``(g * mask_l) @ W_l`` back through the
  layers: no double backward), eager and compiled. The written-out loss is checked against the library's first.
- Both steps under bfloat16 autocast as ``TrainConfig.bf16_updates`` runs them (:func:`ampkit.nn.update_autocast`:
  the matrix products in bfloat16 where the CPU has bfloat16 instructions; parameters, optimiser and losses in
  float32). This one changes the arithmetic: the section also gives how far it moves each gradient and PPO's
  importance ratio at the same weights and batch. ``--no-compile`` leaves the compiled variants out.

Variants run in turn, ``--rounds`` times ``--steps`` steps each, and the table gives each one's median step time
and its speed-up over the first of its kind measured in the same rounds. Run it alone. Usage::

    .venv/bin/python benchmarks/update_kernels.py --out benchmarks/RESULTS.md
"""

from __future__ import annotations

import argparse
import datetime
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch
from torch import nn

from ampkit.adversarial.config import AMPConfig
from ampkit.adversarial.losses import discriminator_loss_fn
from ampkit.adversarial.networks import Discriminator
from ampkit.adversarial.objective import discriminator_objective
from ampkit.adversarial.penalties import logit_regularization, weight_decay_penalty
from ampkit.envs import make_env
from ampkit.nn import guarded_step, update_autocast
from ampkit.rl.policy import ActorCritic
from ampkit.rl.ppo import ppo_loss
from ampkit.train.recipes import make_config

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import append_section, command_line, lscpu_model, uptime  # noqa: E402

Step = Callable[[], None]
CPU = torch.device("cpu")


def written_out_objective(disc: Discriminator, real: torch.Tensor, fake: torch.Tensor, amp: AMPConfig) -> torch.Tensor:
    """:func:`~ampkit.adversarial.objective.discriminator_objective`'s total loss (not WGAN), no double backward.

    For a ReLU MLP the input gradient of the logit is ``w_out (mask_L W_L) ... (mask_1 W_1)``, the masks the
    hidden layers' ReLU gates; written out, the gradient penalty is a plain forward computation. The loss, the
    logit regularisation and the weight decay are the library's functions. ``real``/``fake``: ``[B, D]`` raw
    windows.
    """
    lin = [m for m in disc.modules() if isinstance(m, nn.Linear)]  # the trunk's layers, then the logit layer
    z_real, z_fake = disc.normalize(real).detach(), disc.normalize(fake).detach()
    h, masks = z_real, []
    for layer in lin[:-1]:
        pre = layer(h)
        m = (pre > 0).to(pre.dtype)
        masks.append(m)
        h = pre * m
    real_logit = lin[-1](h).squeeze(-1)
    g = lin[-1].weight.expand(real.shape[0], -1)
    for layer, m in zip(reversed(lin[:-1]), reversed(masks), strict=True):
        g = (g * m) @ layer.weight
    total = discriminator_loss_fn(amp.loss)(real_logit, disc.logits_from_normalized(z_fake))
    total = total + amp.grad_penalty * g.square().sum(-1).mean()
    total = total + amp.logit_reg * logit_regularization(disc.logit_weight())
    return total + amp.weight_decay * weight_decay_penalty(disc.weights())


def ppo_objective(
    model: ActorCritic, obs: torch.Tensor, act: torch.Tensor, rest: tuple[torch.Tensor, ...]
) -> torch.Tensor:
    """PPO's loss on one minibatch, as :func:`ampkit.rl.ppo.ppo_update` takes it.

    ``rest``: old log-probs, advantages, old values, returns. The network's outputs are taken in float32 (a
    no-op without autocast).
    """
    old_lp, adv, old_v, ret = rest
    lp, ent, v = model.evaluate(obs, act)
    return ppo_loss(lp.float(), old_lp, adv, v.float(), old_v, ret, ent.float())[0]


def disc_objective(d: Discriminator, real: torch.Tensor, fake: torch.Tensor, amp: AMPConfig) -> torch.Tensor:
    """The discriminator's loss with the recipe's penalties, as the prior takes it."""
    return discriminator_objective(d, real, fake, amp.loss, amp.grad_penalty, amp.logit_reg, amp.weight_decay)[0]


def ppo_steps(
    obs_dim: int, act_dim: int, batch: int, hidden: tuple[int, ...], with_compiled: bool = True
) -> dict[str, Step]:
    """The PPO minibatch step in its variants, each on its own copy of the same network and one fixed batch.

    ``with_compiled``: also the ``torch.compile``-d variants (a cold compile takes minutes on 2 cores).
    """
    g = torch.Generator().manual_seed(0)
    obs, act = torch.randn(batch, obs_dim, generator=g), torch.randn(batch, act_dim, generator=g)
    rest = tuple(torch.randn(batch, generator=g) for _ in range(4))

    def variant(compiled: bool, fused: bool, bf16: bool = False) -> Step:
        torch.manual_seed(0)
        model = ActorCritic(obs_dim, act_dim, hidden, hidden, -2.3, True)
        opt = torch.optim.Adam(model.parameters(), lr=1e-4, fused=fused or None)

        def loss() -> torch.Tensor:
            with update_autocast(bf16, CPU):
                return ppo_objective(model, obs, act, rest)

        fn = torch.compile(loss) if compiled else loss

        def step() -> None:
            if fused:  # the same arithmetic as guarded_step, its loops replaced by foreach/fused kernels
                opt.zero_grad(set_to_none=True)
                fn().backward()
                nn.utils.clip_grad_norm_(model.parameters(), 1.0, foreach=True)
                opt.step()
            else:
                guarded_step(opt, fn(), model.parameters(), 1.0)

        return step

    out = {"PPO eager (as trained)": variant(False, False), "PPO bf16 autocast": variant(False, False, True)}
    if with_compiled:
        out |= {
            "PPO loss compiled": variant(True, False),
            "PPO compiled + fused Adam + foreach clip": variant(True, True),
        }
    return out


def disc_steps(dim: int, batch: int, amp: AMPConfig, with_compiled: bool = True) -> tuple[dict[str, Step], float]:
    """The discriminator step in its variants, and the written-out loss's largest gradient difference."""
    g = torch.Generator().manual_seed(1)
    real, fake = torch.randn(batch, dim, generator=g), torch.randn(batch, dim, generator=g)

    def disc() -> Discriminator:
        torch.manual_seed(0)
        d = Discriminator(dim, amp.hidden)
        d.normalizer.update(torch.cat((real, fake)))
        return d

    def library(d: Discriminator) -> torch.Tensor:
        return disc_objective(d, real, fake, amp)

    check = disc()
    lib, mine = library(check), written_out_objective(check, real, fake, amp)
    grads = [torch.autograd.grad(x, list(check.parameters())) for x in (lib, mine)]
    diff = max(float((a - b).abs().max()) for a, b in zip(*grads, strict=True))
    a, b = float(lib.detach()), float(mine.detach())
    if abs(a - b) > 1e-5 * abs(a):
        raise SystemExit(f"the written-out objective {b} differs from the library's {a}")

    def variant(kind: str, fused: bool = False, bf16: bool = False) -> Step:
        d = disc()
        opt = torch.optim.Adam(d.parameters(), lr=1e-4, fused=fused or None)
        plain: Callable[[], torch.Tensor] = (lambda: library(d)) if kind == "library" else (
            lambda: written_out_objective(d, real, fake, amp))  # fmt: skip

        def loss() -> torch.Tensor:
            with update_autocast(bf16, CPU):
                return plain().float()

        fn = torch.compile(loss) if kind == "compiled" else loss

        def step() -> None:
            guarded_step(opt, fn(), d.parameters(), None)

        return step

    out = {"disc eager (as trained)": variant("library"), "disc bf16 autocast": variant("library", bf16=True),
           "disc fused Adam": variant("library", True), "disc written-out penalty": variant("eager")}  # fmt: skip
    if with_compiled:
        out["disc written-out penalty, compiled"] = variant("compiled")
    return out, diff


def bf16_errors(obs_dim: int, act_dim: int, batch: int, hidden: tuple[int, ...], dim: int, amp: AMPConfig) -> dict:
    """What bfloat16 autocast changes at the same weights and batch: each step's gradient, PPO's log-probabilities.

    ``ppo_grad`` and ``disc_grad``: ``|g_bf16 - g| / |g|`` over all parameters. ``ratio_sd`` and ``ratio_max``: the
    spread and largest ``|exp(lp_bf16 - lp) - 1|``, the importance ratio a rollout taken in float32 would show
    in a bfloat16 update before any step (it is 1 exactly without autocast).
    """
    g = torch.Generator().manual_seed(2)
    torch.manual_seed(0)
    model = ActorCritic(obs_dim, act_dim, hidden, hidden, -2.3, True)
    obs = torch.randn(batch, obs_dim, generator=g)
    with torch.no_grad():
        act = model.act(obs, generator=g)[0]  # actions as a rollout draws them, near the mean
    rest = tuple(torch.randn(batch, generator=g) for _ in range(4))

    def grads(params: list[torch.Tensor], loss: Callable[[], torch.Tensor], bf16: bool) -> torch.Tensor:
        with update_autocast(bf16, CPU):
            value = loss()
        return torch.cat([x.reshape(-1) for x in torch.autograd.grad(value.float(), params)])

    def ppo() -> torch.Tensor:
        return ppo_objective(model, obs, act, rest)

    params = list(model.parameters())
    a, b = grads(params, ppo, False), grads(params, ppo, True)
    with torch.no_grad():
        lp = model.evaluate(obs, act)[0]
        with update_autocast(True, CPU):
            lp_bf = model.evaluate(obs, act)[0].float()
    ratio = torch.exp(lp_bf - lp) - 1
    real, fake = torch.randn(batch, dim, generator=g), torch.randn(batch, dim, generator=g)
    d = Discriminator(dim, amp.hidden)
    d.normalizer.update(torch.cat((real, fake)))

    def dloss() -> torch.Tensor:
        return disc_objective(d, real, fake, amp)

    dp = list(d.parameters())
    c, e = grads(dp, dloss, False), grads(dp, dloss, True)
    return {"ppo_grad": float((b - a).norm() / a.norm()), "disc_grad": float((e - c).norm() / c.norm()),
            "ratio_sd": float(ratio.std()), "ratio_max": float(ratio.abs().max())}  # fmt: skip


def time_rounds(steps: dict[str, Step], rounds: int, per: int) -> dict[str, float]:
    """Median milliseconds per step of each variant, the variants taking turns ``rounds`` times, ``per`` steps each."""
    for fn in steps.values():  # warm-up: compilation and first-touch allocations
        for _ in range(3):
            fn()
    times: dict[str, list[float]] = {k: [] for k in steps}
    for _ in range(rounds):
        for k, fn in steps.items():
            t = time.perf_counter()
            for _ in range(per):
                fn()
            times[k].append((time.perf_counter() - t) / per * 1e3)
    return {k: statistics.median(v) for k, v in times.items()}


def main() -> None:
    """Time both steps' variants at the recipe's sizes and print or append the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="humanoid-imitate")
    ap.add_argument("--threads", type=int, default=2, help="torch threads (the recipe's update threads on 2 cores)")
    ap.add_argument("--rounds", type=int, default=30)
    ap.add_argument("--steps", type=int, default=5, help="steps per variant per round")
    ap.add_argument("--out", default=None, help="append the section to this markdown file")
    ap.add_argument("--no-compile", action="store_true", help="leave out the torch.compile-d variants")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg = make_config(args.env)
    env = make_env(args.env, 1, 0, threads=1)
    batch = cfg.num_envs * cfg.rollout_steps // cfg.ppo.minibatches
    disc_batch = cfg.amp.batch_size or batch
    before = uptime()
    t0 = time.perf_counter()
    ppo = time_rounds(
        ppo_steps(env.obs_dim, env.action_dim, batch, tuple(cfg.ppo.actor_hidden), not args.no_compile),
        args.rounds,
        args.steps,
    )
    dsteps, diff = disc_steps(env.amp_obs_dim, disc_batch, cfg.amp, not args.no_compile)
    disc = time_rounds(dsteps, args.rounds, args.steps)
    err = bf16_errors(env.obs_dim, env.action_dim, batch, tuple(cfg.ppo.actor_hidden), env.amp_obs_dim, cfg.amp)
    lines = [
        f"\n## One PPO and one discriminator step, eager{'' if args.no_compile else ', compiled'} and in bfloat16 "
        f"({args.env}, {datetime.date.today()})\n",
        f"Command: `{command_line()}`  ",
        f"Machine: {lscpu_model()}; torch {torch.__version__}, {args.threads} threads; `uptime` before: {before}; "
        f"after: {uptime()}  ",
        f"Sizes from the recipe: PPO minibatch {batch} x obs {env.obs_dim}, actions {env.action_dim}, actor and critic "
        f"{tuple(cfg.ppo.actor_hidden)}; discriminator batch {disc_batch} real + {disc_batch} policy windows of "
        f"{env.amp_obs_dim}, hidden {tuple(cfg.amp.hidden)}, loss {cfg.amp.loss}, gradient penalty "
        f"{cfg.amp.grad_penalty}. "
        f"{args.rounds} rounds x {args.steps} steps per variant, in turn; {time.perf_counter() - t0:.0f} s in all"
        f"{'' if args.no_compile else ' (compilation included)'}. The written-out penalty's loss equals the "
        f"library's; its gradients differ by at "
        f"most {diff:.1e}. bfloat16 autocast (matrix products in bfloat16, parameters and losses float32) changes "
        f"the gradient at the same weights and batch by {err['ppo_grad']:.1%} (PPO) and {err['disc_grad']:.1%} "
        f"(discriminator) of its norm; PPO's importance ratio of float32 rollout actions before any step is "
        f"1 +- {err['ratio_sd']:.3f} (largest deviation {err['ratio_max']:.3f}; the clip range is 0.2).\n",
        "| step | variant | median ms per step | speed-up |",
        "|---|---|---:|---:|",
    ]
    for table in (ppo, disc):
        base = next(iter(table.values()))
        for k, v in table.items():
            lines.append(f"| {k.split()[0]} | {k.partition(' ')[2]} | {v:.2f} | {base / v:.2f} |")
    append_section(lines, args.out)


if __name__ == "__main__":
    main()
