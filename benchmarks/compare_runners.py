"""The trainers of ``benchmarks/skrl_compare.py``, one run each: ampkit's ``Trainer`` and skrl's AMP agent.

``run_ampkit_ranks`` is ampkit's ``Trainer`` on torchrun's ranks with the recipe's batch split between them
(:func:`split_for_ranks`): the same update, every phase of an iteration on all the cores.

``run_ampkit`` and ``run_skrl`` train from scratch on ``humanoid-imitate`` for a wall-clock budget and
stop at the first iteration boundary after it: ampkit calls ``Trainer.iterate()`` in a loop; skrl's
``SequentialTrainer`` can only stop after a number of timesteps, so its loop
(``skrl.trainers.torch.Trainer.train``, headless) is stepped here, checking the clock after every
update. Building the environment, the networks and the reference data is timed apart as "setup".
Recorded: env steps, env-steps/s over the training time, and the mean length of the training
episodes that ended in the last iteration (ampkit: its ``episode/length`` statistic; skrl: counted
from the environment's dones by the wrapper below), and the plain mean of that over the last 10
iterations.

The environment is the same for both: ``make_env("humanoid-imitate", 256, seed)`` with its registered
config (MuJoCo stepping threads: the config's default, 0 = every CPU core), through
``ampkit.envs.to_gymnasium`` for skrl (gymnasium ``SAME_STEP`` autoreset; AMP windows in
``infos["amp_obs"]``). Both run with ``torch.set_num_threads(1)`` (the recipe's ``threads``) and
``torch.set_flush_denormal(True)`` (ampkit's ``Trainer`` sets it for the process), on the CPU.

skrl settings, all derived from ``make_config("humanoid-imitate")`` (``RECIPES["humanoid-imitate"]``):

- 256 envs, ``rollouts`` 16, ``learning_epochs`` 4, ``mini_batches`` 4, ``learning_rate`` 1e-4 (one
  Adam for policy, value and discriminator), ``discount_factor`` 0.99, ``gae_lambda`` 0.95,
  ``ratio_clip`` 0.2, ``value_clip`` 0 (off, as ampkit's ``ppo.value_clip=None``), ``value_loss_scale``
  1.0, ``entropy_loss_scale`` 0, ``grad_norm_clip`` 1.0, no learning-rate scheduler (ampkit's
  ``target_kl=None``), ``time_limit_bootstrap`` True, ``mixed_precision`` False, no TensorBoard, no
  checkpoints (``write_interval=0``, ``checkpoint_interval=0``; ampkit's ``iterate()`` writes neither).
- Policy: GaussianMixin, MLP [256, 128] with ELU (ampkit's ``ActorCritic`` uses ELU, not ReLU), output
  layer weights uniform(-0.01, 0.01) and zero bias as in ampkit, a state-independent learned log-std
  from -2.3, ``clip_actions`` False (the env clamps at its ``action_clip``), skrl's default log-std
  clip to [-20, 2]. Value: a separate [256, 128] ELU MLP. Discriminator: [256, 128] ReLU MLP then a
  linear logit with weights uniform(-1, 1) and zero bias (ampkit's ``Discriminator``).
- Observation and AMP-observation preprocessors: ``RunningStandardScaler`` with ``clip_threshold`` 10
  and ``epsilon`` sqrt(1e-5) (ampkit's ``RunningNormalizer`` clamps at 10 and divides by
  sqrt(var + 1e-5)).
- Style reward: skrl's only kind, ``-log(max(1 - sigmoid(d), 1e-4))``, is ampkit's ``gail`` (the
  recipe's); ``style_reward_scale`` = amp.reward_scale * amp.w_style = 2.0 * 1.0 = 2.0. Task reward:
  the wrapper multiplies the env's reward by amp.w_task (0.0 for imitate) and ``task_reward_scale`` is
  1.0, because skrl adds the time-out bootstrap to the *task* reward before scaling it, so
  ``task_reward_scale=0`` would silently drop the bootstrap.
- Discriminator loss: skrl computes ``loss_scale * (0.5 * (BCE_fake + BCE_real) + logit_reg * |w_logit|^2
  + gp * GP + wd * |W|^2)``; ``discriminator_loss_scale`` 2.0 with ``gradient_penalty_scale`` 5.0,
  ``logit_regularization_scale`` 0.025 and ``weight_decay_scale`` 5e-5 gives exactly ampkit's
  ``BCE_real + BCE_fake + 10 GP + 0.05 |w_logit|^2 + 1e-4 |W|^2`` (gradient penalty 10 on real
  samples w.r.t. the normalised features in both). (``gradient_penalty_scale=10`` at skrl's default
  loss scale 5 would weigh the penalty 20x the BCE sum rather than 10x.)
- ``discriminator_batch_size`` 512 (fresh and replay windows each, so every fake batch is 1024 windows,
  half from replay, as ampkit's batch of 1024 with ``replay_fraction`` 0.5); replay buffer of 50,000
  windows (``amp.replay_capacity``); motion dataset of 32,768 reference windows with 2,048 fresh ones
  added per update (``amp_batch_size``), as ampkit's reference bank of 32,768 rewriting 1/16 per
  iteration; ``collect_reference_motions(n)`` is the env's ``sample_reference_amp_obs(n)``. (skrl 2.x
  takes the policy's AMP windows from ``infos["amp_obs"]``; skrl 1.x's ``collect_observation`` and
  ``amp_state_preprocessor`` are gone.)
- Features that never vary in the reference (std < 1e-4 over 4,096 windows) are zeroed inside the
  discriminator model, as ampkit's ``amp.mask_constant_features`` does.

Where skrl's agent cannot match ampkit, and what is used instead:

- Discriminator schedule: skrl takes one discriminator step inside every PPO minibatch step (16 per
  iteration); ampkit takes 8 (``amp.updates_per_ppo_step`` 0.5) with its own Adam.
- Optimiser: skrl steps policy, value and discriminator with one Adam and clips the gradient norm of
  all three together at 1.0; ampkit has two Adams (both lr 1e-4) and clips the policy and value only.
- Real batch: 512 reference windows per discriminator step in skrl (it slices fresh, replay and
  reference batches to the same size) against ampkit's 1024. In skrl's first iteration (empty replay)
  the fresh windows stand in for the replay ones; ampkit draws all 1024 fresh.
- Style reward timing: skrl rewards a rollout with the discriminator before that iteration's update;
  ampkit updates the discriminator first.
- Normalisers: skrl's observation scaler learns from the minibatches of the first PPO epoch, so the
  first ratios are not exactly 1; ampkit updates its normaliser after the PPO epochs. skrl's AMP scaler
  learns from every discriminator batch (fresh, replay and reference); ampkit's from 4,096 reference
  and the 4,096 fresh windows once per iteration.
- Advantages: skrl normalises them over the whole rollout, ampkit per minibatch.
- Feature mask: skrl's gradient penalty sees no gradient on the masked features (the mask is inside
  the model); ampkit's penalty is taken on the masked features too (their inputs are 0).
- Time-outs: gymnasium's ``SAME_STEP`` autoreset returns the next episode's first observation; skrl
  would bootstrap a time-out from that. The loop below hands ``record_transition`` the terminal
  observation (``infos["final_obs"]``) as ``next_observations`` for finished envs instead, so the
  bootstrap is ``V(terminal obs)`` as in ampkit, while the policy acts on the reset observation.
- ampkit's ``iterate()`` also computes ``train/style_distance`` every 10 iterations (cheap); skrl has
  no such measurement.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from collections import deque
from typing import Any

import numpy as np
import torch
from rich.progress import Progress
from torch import nn

from ampkit.train.config import TrainConfig

ENV = "humanoid-imitate"
SKRL_VERSION = "2.1.1"
NAMES = {"ampkit": "ampkit Trainer", "skrl": f"skrl {SKRL_VERSION} AMP",
         "ranks": "ampkit Trainer, 2 ranks x half the envs"}  # fmt: skip


def load1() -> float:
    return os.getloadavg()[0]


def physics_threads(cfg: TrainConfig) -> int:
    """MuJoCo stepping threads of the run's environment (its config's ``threads``; 0 means every core)."""
    from ampkit.train.config import resolved  # here: an older ampkit run as the baseline has no resolved()

    return getattr(resolved(cfg).env_config, "threads", 0) or os.cpu_count() or 1


def process_settings(cfg: TrainConfig) -> None:
    """The process-wide torch state both trainers run under (ampkit's Trainer would set it for both anyway)."""
    torch.set_num_threads(cfg.threads)
    torch.set_flush_denormal(True)


class Meter:
    """Progress of one run: env steps, per-iteration mean episode lengths, the progress bar."""

    def __init__(self, bar: Progress, name: str, budget_s: float) -> None:
        self.bar = bar
        self.budget_s = budget_s
        self.task = bar.add_task(f"{name:<18}", total=budget_s, info="setting up")
        self.lengths: deque[float] = deque(maxlen=10)
        self.last_length = math.nan
        self.t0 = 0.0

    def start(self) -> None:
        """Start the training clock (and the bar's)."""
        self.bar.reset(self.task, total=self.budget_s, info="training")
        self.t0 = time.perf_counter()

    def elapsed(self) -> float:
        """Seconds of training so far."""
        return time.perf_counter() - self.t0

    def iteration(self, steps: int, mean_length: float | None) -> bool:
        """Record one finished iteration; True while the budget is not spent."""
        if mean_length is not None:
            self.last_length = mean_length
            self.lengths.append(mean_length)
        t = self.elapsed()
        info = f"{steps:>9,} env steps  {steps / t:6.0f}/s  episode {self.last_length:5.1f}"
        self.bar.update(self.task, completed=min(t, self.budget_s), info=info)
        return t < self.budget_s

    def result(self, steps: int, iterations: int, setup_s: float, load_before: float) -> dict[str, Any]:
        """The run's numbers (episode lengths None if no episode ended)."""
        t = self.elapsed()
        return {
            "setup_s": round(setup_s, 2),
            "train_s": round(t, 2),
            "iterations": iterations,
            "env_steps": steps,
            "env_steps_per_s": steps / t,
            "episode_length_last_iteration": None if math.isnan(self.last_length) else self.last_length,
            "episode_length_last_10_iterations": float(np.mean(self.lengths)) if self.lengths else None,
            "load1_before": load_before,
            "load1_after": load1(),
        }


def run_ampkit(cfg: TrainConfig, budget_s: float, bar: Progress, ranks: Any = None) -> dict[str, Any]:
    """The ampkit trainer: ``Trainer.iterate()`` until the budget is spent.

    ``ranks``: this process's :class:`ampkit.train.distributed.Ranks` when it is one of several (the
    process group joined). Then all stop at the first iteration where any has spent the budget (an
    all-reduce of the flag), so no rank waits in a collective for one that stopped. None for one process
    (the ``Trainer`` call is then the one a baseline revision without ranks also takes).
    """
    import torch.distributed as dist

    from ampkit.train.trainer import Trainer

    meter, load_before = Meter(bar, NAMES["ampkit" if ranks is None else "ranks"], budget_s), load1()
    process_settings(cfg)
    t0 = time.perf_counter()
    trainer = Trainer(cfg, run_dir=None) if ranks is None else Trainer(cfg, run_dir=None, ranks=ranks)
    setup_s = time.perf_counter() - t0
    if ranks is not None:
        dist.barrier()
    meter.start()
    go = torch.ones(1)
    while go.item() > 0:
        stats = trainer.iterate()
        go.fill_(float(meter.iteration(trainer.steps, stats.get("episode/length"))))
        if ranks is not None:
            dist.all_reduce(go, op=dist.ReduceOp.MIN)
    return meter.result(trainer.steps, trainer.iteration, setup_s, load_before)


def split_for_ranks(cfg: TrainConfig, world: int) -> TrainConfig:
    """``cfg`` for one of ``world`` ranks that together run its batch: ``num_envs / world`` each, one thread each.

    The same update as one process's: DDP averages the ranks' minibatch gradients (each rank's minibatch
    is ``1/world`` of the batch), the normalisers merge exactly (``tests/integration/test_distributed.py``
    checks both to 1e-6), and the discriminator's batch is split the same way, as are its replay buffer
    and the reference bank (each rank holds ``1/world`` of each). Each rank steps MuJoCo
    on one thread and runs its updates on one (``update_threads=1``): ``world`` ranks fill ``world`` cores.
    """
    import dataclasses

    from ampkit.train.config import resolved

    if cfg.num_envs % world:
        raise ValueError(f"num_envs {cfg.num_envs} does not split into {world} equal ranks")
    full = resolved(cfg)
    env_cfg = dataclasses.replace(full.env_config, threads=1)
    a = cfg.amp  # the ranks' replay buffers and reference banks together hold what one process's does
    amp = dataclasses.replace(a, replay_capacity=a.replay_capacity // world, reference_bank=a.reference_bank // world)
    return dataclasses.replace(full, num_envs=cfg.num_envs // world, update_threads=1, env_config=env_cfg, amp=amp)


def run_ampkit_ranks(cfg: TrainConfig, budget_s: float, bar: Progress) -> dict[str, Any]:
    """:func:`run_ampkit` on the ranks torchrun started (this process is one), on :func:`split_for_ranks` of ``cfg``.

    The env steps are all ranks' (``Trainer.steps``); the episode lengths are rank 0's.
    """
    from ampkit.train import distributed

    ranks = distributed.init()
    out = run_ampkit(split_for_ranks(cfg, ranks.world), budget_s, bar, ranks)
    distributed.shutdown()
    return {**out, "ranks": ranks.world, "rank": ranks.rank}


def make_skrl_agent(cfg: TrainConfig, env: Any, device: str) -> Any:
    """The skrl AMP agent for the wrapped environment with the settings of the module docstring."""
    from skrl.agents.torch import ExperimentCfg
    from skrl.agents.torch.amp import AMP, AMP_CFG
    from skrl.memories.torch import RandomMemory
    from skrl.models.torch import DeterministicMixin, GaussianMixin, Model
    from skrl.resources.preprocessors.torch import RunningStandardScaler

    from ampkit.nn import mlp

    p, a = cfg.ppo, cfg.amp
    obs_space, act_space = env.observation_space, env.action_space
    amp_space = env.amp_observation_space

    class Policy(GaussianMixin, Model):
        """Gaussian policy: ampkit's actor MLP (ELU) and a state-independent learned log-std."""

        def __init__(self) -> None:
            Model.__init__(self, observation_space=obs_space, action_space=act_space, device=device)
            GaussianMixin.__init__(self, clip_actions=False, reduction="sum")
            self.net = mlp(self.num_observations, p.actor_hidden, self.num_actions, nn.ELU)
            nn.init.uniform_(self.net[-1].weight, -0.01, 0.01)
            nn.init.zeros_(self.net[-1].bias)
            self.log_std_parameter = nn.Parameter(torch.full((self.num_actions,), float(p.init_log_std)))
            self.log_std_parameter.requires_grad_(p.learn_std)

        def compute(self, inputs: dict[str, Any], role: str = "") -> tuple[torch.Tensor, dict[str, Any]]:
            """Mean actions and the log-std."""
            return self.net(inputs["observations"]), {"log_std": self.log_std_parameter}

    class Value(DeterministicMixin, Model):
        """State value: ampkit's critic MLP (ELU)."""

        def __init__(self) -> None:
            Model.__init__(self, observation_space=obs_space, action_space=act_space, device=device)
            DeterministicMixin.__init__(self, clip_actions=False)
            self.net = mlp(self.num_observations, p.critic_hidden, 1, nn.ELU)

        def compute(self, inputs: dict[str, Any], role: str = "") -> tuple[torch.Tensor, dict[str, Any]]:
            """``[B, 1]`` values."""
            return self.net(inputs["observations"]), {}

    class Discriminator(DeterministicMixin, Model):
        """ampkit's discriminator layout (ReLU trunk, logit layer last) with its constant-feature mask."""

        def __init__(self, mask: torch.Tensor) -> None:
            Model.__init__(self, observation_space=amp_space, action_space=act_space, device=device)
            DeterministicMixin.__init__(self, clip_actions=False)
            self.register_buffer("feature_mask", mask)
            self.trunk = mlp(self.num_observations, a.hidden[:-1], a.hidden[-1])
            self.relu = nn.ReLU()  # not "act": that is the mixin's method
            self.logit = nn.Linear(a.hidden[-1], 1)  # registered last: skrl regularises modules()[-1]
            nn.init.uniform_(self.logit.weight, -1.0, 1.0)
            nn.init.zeros_(self.logit.bias)

        def compute(self, inputs: dict[str, Any], role: str = "") -> tuple[torch.Tensor, dict[str, Any]]:
            """``[B, 1]`` logits of (normalised) AMP windows."""
            return self.logit(self.relu(self.trunk(inputs["observations"] * self.feature_mask))), {}

    reference = torch.as_tensor(env.sample_reference_amp_obs(4096))
    mask = (reference.double().std(dim=0) >= 1e-4).float() if a.mask_constant_features else torch.ones(amp_space.shape)
    models = {"policy": Policy(), "value": Value(), "discriminator": Discriminator(mask)}
    scaler = {"clip_threshold": 10.0, "epsilon": math.sqrt(1e-5), "device": device}
    if a.learning_rate != p.learning_rate:
        print(f"note: skrl has one optimiser; lr {p.learning_rate} (ampkit's discriminator lr is {a.learning_rate})")
    bank_refresh = a.reference_bank // a.reference_bank_slices if a.reference_bank else 2048
    agent_cfg = AMP_CFG(
        rollouts=cfg.rollout_steps,
        learning_epochs=p.epochs,
        mini_batches=p.minibatches,
        discount_factor=p.gamma,
        gae_lambda=p.lam,
        learning_rate=p.learning_rate,
        observation_preprocessor=RunningStandardScaler,
        observation_preprocessor_kwargs={"size": obs_space, **scaler},
        amp_observation_preprocessor=RunningStandardScaler,
        amp_observation_preprocessor_kwargs={"size": amp_space, **scaler},
        grad_norm_clip=p.max_grad_norm,
        ratio_clip=p.clip,
        value_clip=p.value_clip or 0.0,
        entropy_loss_scale=p.entropy_coef,
        value_loss_scale=p.value_coef,
        discriminator_loss_scale=2.0,  # with the halved terms below: ampkit's objective exactly
        amp_batch_size=bank_refresh,
        task_reward_scale=1.0,  # w_task is applied in the wrapper (see the docstring)
        style_reward_scale=a.reward_scale * a.w_style,
        discriminator_batch_size=round(cfg.num_envs * cfg.rollout_steps // p.minibatches * (1 - a.replay_fraction)),
        discriminator_logit_regularization_scale=a.logit_reg / 2,
        discriminator_gradient_penalty_scale=a.grad_penalty / 2,
        discriminator_weight_decay_scale=a.weight_decay / 2,
        time_limit_bootstrap=True,
        mixed_precision=False,
        experiment=ExperimentCfg(  # nothing is written there: no writer, no checkpoints
            directory=tempfile.gettempdir(), experiment_name="skrl_compare", write_interval=0, checkpoint_interval=0
        ),
    )
    agent = AMP(
        models=models,
        memory=RandomMemory(memory_size=cfg.rollout_steps, num_envs=env.num_envs, device=device),
        observation_space=obs_space,
        action_space=act_space,
        device=device,
        cfg=agent_cfg,
        amp_observation_space=amp_space,
        motion_dataset=RandomMemory(memory_size=a.reference_bank or 200_000, device=device),
        reply_buffer=RandomMemory(memory_size=a.replay_capacity, device=device),
        collect_reference_motions=lambda n: torch.as_tensor(env.sample_reference_amp_obs(n), device=device),
    )
    return agent, agent_cfg


def wrap_for_skrl(gym_env: Any, w_task: float) -> Any:
    """The skrl gymnasium wrapper, plus torch AMP windows, ``w_task``, terminal observations and episode lengths."""
    import gymnasium
    from skrl.envs.wrappers.torch.gymnasium_envs import GymnasiumWrapper

    class AmpkitWrapper(GymnasiumWrapper):
        """``GymnasiumWrapper`` over ``ampkit.envs.to_gymnasium``: what skrl's AMP agent needs from the env."""

        def __init__(self, env: Any) -> None:
            super().__init__(env)
            self.amp_observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (env.amp_obs_dim,), np.float32)
            self.ep_length = torch.zeros(env.num_envs)
            self.finished: list[torch.Tensor] = []
            self.final_observations: torch.Tensor | None = None

        def step(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, Any]:
            """The skrl step, AMP windows as a tensor, the task reward times ``w_task``, episode bookkeeping."""
            obs, reward, terminated, truncated, info = super().step(actions)
            info["amp_obs"] = torch.as_tensor(info["amp_obs"], device=self.device)
            done = (terminated | truncated).view(-1).cpu()
            self.final_observations = obs
            if done.any():
                final = obs.clone()
                final[done.to(final.device)] = torch.as_tensor(info["final_obs"], device=obs.device)[done]
                self.final_observations = final
            self.ep_length += 1
            self.finished.append(self.ep_length[done].clone())
            self.ep_length[done] = 0
            return obs, reward * w_task, terminated, truncated, info

        def pop_mean_length(self) -> float | None:
            """Mean length of the episodes that ended since the last call (None if none did)."""
            lengths = torch.cat(self.finished) if self.finished else torch.zeros(0)
            self.finished.clear()
            return float(lengths.mean()) if lengths.numel() else None

    return AmpkitWrapper(gym_env)


def run_skrl(cfg: TrainConfig, budget_s: float, bar: Progress) -> dict[str, Any]:
    """The skrl AMP agent, its trainer loop stepped here until the budget is spent."""
    import skrl
    from skrl.utils import ScopedTimer, set_seed

    from ampkit.envs import make_env, to_gymnasium

    if skrl.__version__ != SKRL_VERSION:
        print(f"warning: skrl {skrl.__version__} installed; the settings here were read from skrl {SKRL_VERSION}")
    meter, load_before = Meter(bar, NAMES["skrl"], budget_s), load1()
    process_settings(cfg)
    t0 = time.perf_counter()
    set_seed(cfg.seed)
    device = "cpu"
    env = wrap_for_skrl(to_gymnasium(make_env(cfg.env, cfg.num_envs, cfg.seed)), cfg.amp.w_task)
    agent, agent_cfg = make_skrl_agent(cfg, env, device)
    agent.init()  # fills the motion dataset
    setup_s = time.perf_counter() - t0
    timesteps = 10**12  # nominal: nothing in this setup reads it (no schedulers, writers or checkpoints)
    meter.start()
    # skrl.trainers.torch.Trainer.train, headless, for one agent; stops at an update by the clock
    agent.enable_training_mode(True)
    observations, infos = env.reset()
    states = env.state()
    timestep = 0
    while True:
        agent.pre_interaction(timestep=timestep, timesteps=timesteps)
        with torch.no_grad():
            with ScopedTimer() as timer:
                actions, outputs = agent.act(observations, states, timestep=timestep, timesteps=timesteps)
                agent.track_data("Stats / Inference time (ms)", timer.elapsed_time_ms)
            with ScopedTimer() as timer:
                next_observations, rewards, terminated, truncated, infos = env.step(actions)
                next_states = env.state()
                agent.track_data("Stats / Env stepping time (ms)", timer.elapsed_time_ms)
            agent.record_transition(
                observations=observations,
                states=states,
                actions=actions,
                rewards=rewards,
                next_observations=env.final_observations,  # terminal obs of finished envs (see docstring)
                next_states=next_states,
                terminated=terminated,
                truncated=truncated,
                infos=infos,
                timestep=timestep,
                timesteps=timesteps,
            )
        agent.post_interaction(timestep=timestep, timesteps=timesteps)
        observations, states = next_observations, next_states
        timestep += 1
        if timestep % agent_cfg.rollouts == 0:  # an update just ran
            agent.tracking_data.clear()  # never written (write_interval 0); keep it from growing
            if not meter.iteration(timestep * env.num_envs, env.pop_mean_length()):
                break
    out = meter.result(timestep * env.num_envs, timestep // agent_cfg.rollouts, setup_s, load_before)
    return out


RUNNERS = {"ampkit": run_ampkit, "skrl": run_skrl, "ranks": run_ampkit_ranks}
