"""The training loop, and the only place that sequences it.

collect -> features -> discriminator update -> rewards ``w_task r_task + w_style r_style`` ->
GAE and PPO update -> observation statistics -> log -> checkpoint. (``overlap_discriminator``: the
discriminator's update on a rollout runs beside the next one, :mod:`ampkit.train.deferred_disc`.)
"""

from __future__ import annotations

import signal
import time
from contextlib import ExitStack
from pathlib import Path
from types import FrameType
from typing import Any

import torch

from ampkit.adversarial.prior import StylePrior, per_style_means
from ampkit.adversarial.reference_bank import ReferenceBank
from ampkit.adversarial.rewards import combine_rewards
from ampkit.envs import VecEnv
from ampkit.envs.character_env import CharacterEnvConfig
from ampkit.envs.curriculum import SOMETIMES_LOGGED, ThresholdCurriculum
from ampkit.envs.vec_env import CurriculumEnv, reference_by_style, style_data
from ampkit.errors import ConfigError
from ampkit.eval.metrics import style_distance
from ampkit.eval.plots import plot_logged_curves
from ampkit.nn import update_autocast
from ampkit.rl.gae import compute_gae
from ampkit.rl.ppo import ppo_update
from ampkit.rl.storage import RolloutStorage
from ampkit.train import checkpoint as ckpt
from ampkit.train import distributed as dist
from ampkit.train.builders import build_policy, env_state, make_train_env
from ampkit.train.collector import Episodes, Prefetch, collect_rollout, load_ready, ready_state
from ampkit.train.config import TrainConfig, resolved
from ampkit.train.deferred_disc import DeferredDiscUpdate, beside
from ampkit.train.distributed import Ranks, TorchSync, learner_device, local_rank, rank_seed, rank_state, split_state
from ampkit.train.health import HealthCounter, require_finite_state
from ampkit.train.logging import RunLogger
from ampkit.train.run_lock import RunLock


class Trainer:
    """AMP (or, with ``amp.enabled=False``, task-only) PPO on one registered environment."""

    def __init__(
        self, cfg: TrainConfig, run_dir: str | Path | None = None, env: VecEnv | None = None, ranks: Ranks | None = None
    ) -> None:
        """Seed everything, build the environment, the networks and their two separate optimisers.

        ``ranks``: this process's rank among several trainer processes (:mod:`ampkit.train.distributed`,
        whose process group must be initialised); each rank owns ``cfg.num_envs`` environments.
        """
        cfg = resolved(cfg)  # the environment's whole config is saved with the run
        self.cfg = cfg
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.ranks = ranks or Ranks()
        self.device = learner_device(cfg.device, local_rank())
        self.sync = TorchSync(self.ranks.world, self.device) if self.ranks.world > 1 else None
        seed = rank_seed(cfg.seed, self.ranks.rank)  # cfg.seed itself on rank 0
        torch.set_num_threads(cfg.threads)
        torch.set_flush_denormal(True)
        torch.manual_seed(cfg.seed)  # the same networks on every rank (and rank 0's are broadcast below)
        self.gen = torch.Generator().manual_seed(seed + 1)
        self.env = env if env is not None else make_train_env(cfg, self.ranks.rank)
        e = self.env
        self.policy = build_policy(cfg, e, self.device)
        self.policy_opt = torch.optim.Adam(self.policy.parameters(), lr=cfg.ppo.learning_rate)
        self.style_ids = torch.zeros(cfg.rollout_steps, e.num_envs, dtype=torch.long)
        self.prior = StylePrior(e.amp_obs_dim, cfg.amp, style_data(e)) if cfg.amp.enabled else None
        if self.prior is not None:
            self.prior.discs.to(self.device)  # in place: the optimisers keep their parameters
        self.bank: ReferenceBank | None = None
        if self.prior is not None and cfg.amp.reference_bank:
            a = cfg.amp
            self.bank = ReferenceBank(lambda n, g: reference_by_style(e, n, g), a.reference_bank,
                                      a.reference_bank_slices, seed)  # fmt: skip
        self.metric_gen = torch.Generator().manual_seed(seed + 2)  # metrics never touch training's draws
        self.disc_gen = torch.Generator().manual_seed(seed + 3)  # the discriminator's draws with overlap_updates
        self.deferred = (DeferredDiscUpdate(lambda w, ids: self.update_discriminator(w, self.disc_gen, ids))
                         if cfg.overlap_discriminator and self.prior is not None else None)  # fmt: skip
        dist.check_one_process(cfg, self.ranks.world)
        self.masked_features = 0
        if self.prior is not None and cfg.amp.mask_constant_features:
            g = torch.Generator().manual_seed(seed + 5)  # not the env's: it draws the resets
            self.masked_features = self.prior.mask_constant_features(reference_by_style(e, 4096, g))
        self.storage = RolloutStorage(cfg.rollout_steps, e.num_envs, e.obs_dim, e.action_dim, e.amp_obs_dim)
        # overlap_rollout: a second storage for the rollout collecting in the background, the policy copy that
        # collects it, and its own random source (PPO's minibatches draw from self.gen at the same time)
        self.act_gen = torch.Generator().manual_seed(seed + 4)
        self.prefetch: Prefetch | None = None
        if cfg.overlap_rollout:
            spare = RolloutStorage(cfg.rollout_steps, e.num_envs, e.obs_dim, e.action_dim, e.amp_obs_dim)
            self.prefetch = Prefetch(spare, torch.zeros_like(self.style_ids), build_policy(cfg, e, self.device),
                                     cfg.max_skipped_iterations)  # fmt: skip
        self._ready: dict[str, float] | None = None  # statistics of a drained rollout not yet trained on
        self._range: tuple[str, Any] | None = None  # a curriculum range waiting for the background rollout
        self.curriculum = ThresholdCurriculum(cfg.curriculum) if cfg.curriculum is not None else None
        self.update_curriculum()  # the first episodes already draw from the level-0 range
        self.obs = e.reset()
        self.episodes = Episodes(torch.zeros(e.num_envs), torch.zeros(e.num_envs))
        self.steps = 0
        self.iteration = 0
        self._stop = False
        self._eval_env: Any = None  # the periodic evaluation's environment, built on first use
        self.health = HealthCounter(cfg.max_skipped_iterations)  # NaN/inf repairs (ampkit.train.health)
        if self.sync is not None:
            torch.manual_seed(seed)  # each rank's own draws from here on
            self.sync.broadcast_module(self.policy)
            if self.prior is not None:
                self.sync.broadcast_module(self.prior.discs)

    @property
    def iterations(self) -> int:
        """PPO iterations to reach ``cfg.total_steps``, counted over all ranks (``cfg.iterations`` for one)."""
        return max(1, -(-self.cfg.total_steps // (self.cfg.steps_per_iteration * self.ranks.world)))

    # --- phases ----------------------------------------------------------------------------
    def collect(self) -> dict[str, float]:
        """Step the environments ``rollout_steps`` times with the current policy into the storage.

        With ``overlap_rollout``, the one the last iteration began in the background (by the policy before its update).
        """
        self.drain()
        if self._ready is not None:
            out, self._ready = self._ready, None
            return out
        gen = self.act_gen if self.cfg.overlap_rollout else self.gen
        self.obs, out = collect_rollout(self.policy, self.env, self.obs, self.storage, self.style_ids, self.episodes,
                                        gen, self.health)  # fmt: skip
        self.steps += self.storage.num_steps * self.storage.num_envs * self.ranks.world
        return out

    def drain(self) -> None:
        """Wait for the rollout collecting in the background (if any); the next iteration trains on it."""
        if not self.prefetching:
            return
        assert self.prefetch is not None
        self.obs, out, health, (self.storage, self.style_ids) = self.prefetch.join((self.storage, self.style_ids))
        for k, v in health.take().items():
            self.health.add(k.removeprefix("health/"), v)
        self.steps += self.storage.num_steps * self.storage.num_envs * self.ranks.world
        self._ready = out
        if self._range is not None:  # a curriculum level reached while it ran applies from now on
            (target, r), self._range = self._range, None
            assert isinstance(self.env, CurriculumEnv)
            self.env.set_curriculum_range(target, r)

    @property
    def prefetching(self) -> bool:
        """Whether the next rollout is being collected in the background (``overlap_rollout``)."""
        return self.prefetch is not None and self.prefetch.running

    def _should_prefetch(self) -> bool:
        """Overlap the next rollout with this update, unless a checkpoint or the end comes after it."""
        c, nxt = self.cfg, self.iteration + 1
        return c.overlap_rollout and not self._stop and nxt % c.checkpoint_every != 0 and nxt < self.iterations

    def _disc_schedule(self, n_fake: int) -> tuple[int, int]:
        """``(discriminator steps per iteration, batch size)`` for ``n_fake`` fresh policy windows."""
        a, p = self.cfg.amp, self.cfg.ppo
        steps = max(1, round(a.updates_per_ppo_step * p.epochs * p.minibatches))
        return steps, a.batch_size or max(1, n_fake // p.minibatches)

    def update_discriminator(self, fake_all: torch.Tensor, gen: Any = None, ids: Any = None) -> dict[str, float]:
        """The style prior's iteration on windows ``[M, D]`` made under styles ``ids [M]`` (:meth:`StylePrior.update`).

        ``gen``: the random source of its draws (default: training's own); ``ids``: default this rollout's.
        """
        assert self.prior is not None
        g = self.gen if gen is None else gen
        steps, bs = self._disc_schedule(fake_all.shape[0])
        if self.bank is not None:
            self.bank.refresh()
        ids = self.style_ids.reshape(-1) if ids is None else ids
        with update_autocast(self.cfg.bf16_updates, self.device):
            return self.prior.update(lambda n: self.reference_windows(n, g), fake_all, ids, steps, bs, g, self.sync)

    def reference_windows(self, n: int, gen: torch.Generator | None = None) -> dict[int, torch.Tensor]:
        """``{style: [n, D]}`` reference windows for the discriminator: from the bank if there is one."""
        g = self.gen if gen is None else gen  # never the env's own source: it draws the resets
        if self.bank is not None:
            return self.bank.sample(n, g)
        return reference_by_style(self.env, n, g)

    def batch_style_distance(self, fake_all: torch.Tensor) -> float:
        """Style distance of this rollout's windows ``[M, D]`` to as many reference windows (pooled over styles)."""
        n = fake_all.shape[0]
        real = torch.cat(list(self.reference_windows(n, self.metric_gen).values()))
        if real.shape[0] > n:
            real = real[torch.randperm(real.shape[0], generator=self.metric_gen)[:n]]
        return style_distance(fake_all, real)

    @torch.no_grad()
    def compute_rewards(self, fake_all: torch.Tensor) -> dict[str, float]:
        """Fill ``storage.rewards``: the task reward alone, or ``w_task r_task + w_style r_style``."""
        st, a = self.storage, self.cfg.amp
        if self.prior is None:
            st.rewards.copy_(st.task_rewards)
            return {}
        r_style = self.prior.reward(fake_all, self.style_ids.reshape(-1)).reshape(st.rewards.shape)
        bad = ~torch.isfinite(r_style)
        if bad.any():
            self.health.add("nonfinite_style_rewards", int(bad.sum()))
            r_style = r_style.masked_fill(bad, 0.0)
        st.rewards.copy_(combine_rewards(st.task_rewards, r_style, a.w_task, a.w_style))
        out = {"reward/style": float(r_style.mean()), "reward/total": float(st.rewards.mean())}
        if (n := self.prior.num_styles) > 1:  # which style's discriminator pays its policy least
            out |= per_style_means(r_style.reshape(-1), self.style_ids.reshape(-1), n, "reward/style")
        return out

    def update_policy(self) -> dict[str, float]:
        """GAE, PPO epochs, then the obs normaliser (after: ratios start at 1, but for overlap_rollout's old actor)."""
        st, p = self.storage, self.cfg.ppo
        st.advantages, st.returns = compute_gae(
            st.rewards, st.values, st.next_values, st.terminated, st.dones, p.gamma, p.lam
        )
        with update_autocast(self.cfg.bf16_updates, self.device):
            stats = ppo_update(self.policy, self.policy_opt, st, self.cfg.ppo, self.gen, self.sync)
        self.policy.obs_norm.update(st.obs.reshape(-1, st.obs.shape[-1]), self.sync)
        return stats

    def iterate(self) -> dict[str, float]:
        """One full iteration of the loop; returns its statistics."""
        t0 = time.perf_counter()
        # overlap_discriminator: the discriminator's update on the last rollout runs beside this one
        stats = self.deferred.beside(self.collect) if self.deferred is not None else self.collect()
        fake_all = self.storage.amp_obs.reshape(-1, self.storage.amp_obs.shape[-1])
        if self._should_prefetch():
            assert self.prefetch is not None
            self.prefetch.start(self.policy, self.env, self.obs, self.episodes, self.act_gen)
        try:
            self._update(stats, fake_all)
        except BaseException:
            self.drain()  # no thread keeps stepping the environment after an error
            raise
        # on the stochastic training batch: a cheap trend only; the periodic evaluation's eval/style_distance
        # (character envs) is measured on deterministic episodes beside its noise floor
        every = self.cfg.style_distance_every
        if every and self.iteration % every == 0:
            stats["train/style_distance"] = self.batch_style_distance(fake_all)
        stats.update(self.health.take())
        n = self.storage.num_steps * self.storage.num_envs * self.ranks.world
        stats["perf/steps_per_s"] = n / (time.perf_counter() - t0)
        stats.update(self.update_curriculum(stats))
        self.iteration += 1
        return stats

    def _update(self, stats: dict[str, float], fake_all: torch.Tensor) -> None:
        """The discriminator and PPO updates on this rollout (their statistics into ``stats``), then health checks."""
        c = self.cfg  # physics idle till the next rollout; overlap_updates: its two updates share the threads
        half, side = max(1, (c.update_threads or c.threads) // 2), c.overlap_updates and self.prior is not None
        threads = None if self.prefetching else half if side else c.update_threads
        if threads is not None:
            torch.set_num_threads(threads)
        try:
            self._updates(stats, fake_all)
        finally:
            if threads is not None:
                torch.set_num_threads(self.cfg.threads)

    def _updates(self, stats: dict[str, float], fake_all: torch.Tensor) -> None:
        if self.prior is not None and self.cfg.overlap_updates:  # rewards first, then the two updates side by side
            stats.update(self.compute_rewards(fake_all))
            stats.update(beside(lambda: self.update_discriminator(fake_all, self.disc_gen), self.update_policy))
        elif self.deferred is not None:  # rewards from the discriminator as the last rollout left it
            stats.update(self.compute_rewards(fake_all))
            stats.update(self.update_policy())
            self.deferred.defer(fake_all, self.style_ids.reshape(-1))
        else:
            if self.prior is not None:
                stats.update(self.update_discriminator(fake_all))
            stats.update(self.compute_rewards(fake_all))
            stats.update(self.update_policy())
        nets: dict[str, torch.nn.Module] = {"policy": self.policy}
        if self.prior is not None:
            nets["discriminator"] = self.prior.discs
        self.health.check_update(self.iteration, stats, nets)

    def update_curriculum(self, stats: dict[str, float] | None = None) -> dict[str, float]:
        """Feed ``stats[metric]`` (if given) to the curriculum and set the env's range to its level.

        Returns ``curriculum/level``, ``curriculum/low`` and ``curriculum/high`` for the log (empty
        without a curriculum). An iteration without the metric (no episode ended) changes nothing.
        """
        cur = self.curriculum
        if cur is None:
            return {}
        c = cur.cfg
        if stats is not None and c.metric in stats:
            cur.update(stats[c.metric])
        elif stats is not None and not c.metric.startswith(SOMETIMES_LOGGED):
            known = sorted(stats)
            raise ConfigError(f"curriculum.metric {c.metric!r} is not a training statistic; choose from {known}")
        if stats is not None and self.sync is not None:  # rank 0's statistics decide for every rank
            cur.load_state_dict(self.sync.broadcast(cur.state_dict()))
        if not isinstance(self.env, CurriculumEnv):
            raise ConfigError(f"curriculum: env {self.cfg.env!r} has no ranges to widen (use a character environment)")
        r = cur.range
        if self.prefetching:  # the background rollout keeps the range it started with
            self._range = (c.target, r)
        else:
            self.env.set_curriculum_range(c.target, r)
        return {"curriculum/level": cur.level, "curriculum/low": r.low, "curriculum/high": r.high}

    # --- the loop --------------------------------------------------------------------------
    def periodic_eval(self) -> dict[str, float]:
        """For character environments: :func:`ampkit.train.rollout.training_eval` (``eval/*``); else nothing."""
        from ampkit.train.rollout import training_eval

        if not isinstance(self.cfg.env_config, CharacterEnvConfig):
            return {}
        out, self._eval_env = training_eval(self.policy, self.cfg, self._eval_env)
        return out

    def _on_sigint(self, signum: int, frame: FrameType | None) -> None:
        if self._stop:  # a second Ctrl-C (or SIGTERM) stops at once
            raise KeyboardInterrupt
        self._stop = True

    def train(self, progress: bool = True) -> dict[str, float]:
        """Run iterations up to :attr:`iterations` (from where a resumed run stopped), logging and checkpointing.

        Ctrl-C or SIGTERM finishes the current iteration, writes a checkpoint and returns (a second one aborts).
        With several ranks, rank 0 takes the run directory's lock first and tells the others whether it could.
        A run that has met its budget takes the lock, clears a killed trainer's temporaries and draws its learning
        curves (a kill may have come between its last checkpoint and them); it trains and rewrites nothing else.
        """
        if self.run_dir is None:
            return self._train(progress)
        done = self.iteration >= self.iterations  # _train would rewrite the checkpoint (with a lowered budget)
        with ExitStack() as stack:
            if self.ranks.main:
                try:
                    stack.enter_context(RunLock(self.run_dir))  # before anything is written
                except BaseException:
                    if self.sync is not None:
                        self.sync.broadcast(False)
                    raise
                if self.sync is not None:
                    self.sync.broadcast(True)
                ckpt.remove_stale_temporaries(self.run_dir)  # left by a trainer killed mid-write
                if not done:
                    ckpt.write_run_info(self.run_dir, self.cfg, self.steps)
            elif self.sync is not None and not self.sync.broadcast(None):
                raise ConfigError(f"{self.run_dir}: rank 0 could not take the run directory (see its message)")
            if done and self.ranks.main:  # the curves a kill after the last checkpoint may have left undrawn
                plot_logged_curves(self.run_dir)
            return {} if done else self._train(progress)

    def _train(self, progress: bool) -> dict[str, float]:
        stats: dict[str, float] = {}
        cfg = self.cfg
        old: dict[int, Any] = {}
        try:  # Ctrl-C, and SIGTERM (what clusters and Ray send on preemption): finish, checkpoint, return
            for sig in (signal.SIGINT, signal.SIGTERM):
                old[sig] = signal.signal(sig, self._on_sigint)
        except ValueError:  # not the main thread
            pass
        main, total = self.ranks.main, self.iterations
        try:
            log_dir = self.run_dir if main else None
            with RunLogger(log_dir, total * cfg.steps_per_iteration * self.ranks.world, progress and main,
                           self.steps) as log:  # fmt: skip
                while self.iteration < total and not self._stop:
                    it = self.iteration
                    stats = self.iterate()
                    if main and cfg.eval_every and (it + 1) % cfg.eval_every == 0:
                        stats.update(self.periodic_eval())
                    if self.sync is not None:  # Ctrl-C or SIGTERM on any rank stops them all after this iteration
                        self._stop = self.sync.any(self._stop)
                    if it % cfg.log_every == 0 or self.iteration == total or self._stop:
                        log.log(self.steps, stats)
                    if self.run_dir is not None and (it + 1) % cfg.checkpoint_every == 0:
                        self.save()
            if self.deferred is not None:  # the last rollout's discriminator update, with or without a checkpoint
                self.deferred.flush()
            if self.run_dir is not None:
                self.save()
                if main:  # learning_curves.png, once some metrics are logged
                    plot_logged_curves(self.run_dir)
        finally:
            for num, handler in old.items():
                signal.signal(num, handler)
        return stats

    def state_dict(self) -> dict[str, Any]:
        """Everything a checkpoint holds for an exact resume (tensors and plain numbers only).

        A rollout still collecting in the background (``overlap_rollout``) is waited for first and saved
        (an interrupt, or a ``save`` between the scheduled checkpoints), so that the resumed run trains on it.
        A deferred discriminator update (``overlap_discriminator``) runs first, so none is left pending.
        """
        self.drain()
        if self.deferred is not None:
            self.deferred.flush()
        state: dict[str, Any] = {
            "policy": self.policy.state_dict(),
            "policy_opt": self.policy_opt.state_dict(),
            "iteration": self.iteration,
            "steps": self.steps,
            "dims": torch.tensor([self.env.obs_dim, self.env.action_dim, self.env.amp_obs_dim]),
            "obs": self.obs.clone(),
            "ep_return": self.episodes.ret.clone(),
            "ep_length": self.episodes.length.clone(),
            "gen": self.gen.get_state(),
            "torch_rng": torch.get_rng_state(),
            "metric_gen": self.metric_gen.get_state(),
            "disc_gen": self.disc_gen.get_state(),
            "act_gen": self.act_gen.get_state(),
            "env": env_state(self.env),
            "health_skipped": self.health.skipped_in_a_row,  # iterations in a row whose PPO steps were all skipped
        }
        if self.prior is not None:
            state["prior"] = self.prior.state_dict()
        if self.bank is not None:
            state["reference_bank"] = self.bank.state_dict()
        if self.curriculum is not None:
            state["curriculum"] = self.curriculum.state_dict()
        if self.deferred is not None:  # a flushed update's statistics, logged with the next iteration
            state["disc_ready"] = dict(self.deferred.ready)
        if self._ready is not None:  # the rollout collected in the background, not yet trained on
            state["ready_rollout"] = ready_state(self.storage, self.style_ids, self._ready, self.health)
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (the same config and environment size)."""
        self.policy.load_state_dict(state["policy"])
        self.policy_opt.load_state_dict(state["policy_opt"])
        self.iteration, self.steps = int(state["iteration"]), int(state["steps"])
        self.obs = state["obs"].clone()
        self.episodes = Episodes(state["ep_return"].clone(), state["ep_length"].clone())
        ready = state.get("ready_rollout")
        self._ready = None if ready is None else load_ready(self.storage, self.style_ids, self.health, ready)
        self.gen.set_state(state["gen"])
        torch.set_rng_state(state["torch_rng"])
        self.env.load_state_dict(state["env"])
        if self.prior is not None:
            self.prior.load_state_dict(state["prior"])
        if self.bank is not None:
            self.bank.load_state_dict(state["reference_bank"])
        for key in ("metric_gen", "disc_gen", "act_gen"):  # older checkpoints lack them
            if key in state:
                getattr(self, key).set_state(state[key])
        self.health.skipped_in_a_row = int(state.get("health_skipped", 0))
        if self.deferred is not None:
            self.deferred.ready = dict(state.get("disc_ready", {}))
        if self.curriculum is not None:
            self.curriculum.load_state_dict(state["curriculum"])
            self.update_curriculum()

    @classmethod
    def resume(cls, run_dir: str | Path, total_steps: int | None = None, ranks: Ranks | None = None) -> Trainer:
        """A trainer that continues the run in ``run_dir`` exactly where its last checkpoint stopped.

        Args:
            run_dir: a directory written by :meth:`train`.
            total_steps: a new step budget (default: the run's own).
            ranks: this process's rank, for a run of several (as many as wrote the checkpoint).
        """
        cfg, state = ckpt.load_checkpoint(run_dir)
        if total_steps is not None:
            from ampkit.train.config import with_overrides

            cfg = with_overrides(cfg, {"total_steps": total_steps})
        state = rank_state(state, ranks or Ranks(), f"{run_dir}")
        trainer = cls(cfg, run_dir, ranks=ranks)
        ckpt.check_dims(run_dir, state, [trainer.env.obs_dim, trainer.env.action_dim, trainer.env.amp_obs_dim], cfg.env)
        ckpt.load_or_explain(run_dir, trainer.load_state_dict, state)
        return trainer

    def save(self) -> Path:
        """Write a snapshot and the checkpoint (atomically), keeping the last ``keep_checkpoints`` snapshots.

        The snapshot goes first: a kill between the two leaves the previous checkpoint, and the
        resumed run repeats this iteration and rewrites the same snapshot, so no snapshot goes missing.
        """
        if self.run_dir is None:
            raise ValueError("this trainer has no run directory")
        state = self.state_dict()
        require_finite_state(state, str(self.run_dir / "checkpoint.pt"))  # a non-finite checkpoint is never written
        if self.sync is not None:  # every rank's own state goes into rank 0's checkpoint
            shared, local = split_state(state)
            gathered = self.sync.gather(local, self.ranks)
            if gathered is None:
                return self.run_dir / "checkpoint.pt"  # written by rank 0
            state = {**shared, "ranks": gathered}
        if self.cfg.keep_checkpoints:
            light = {k: v for k, v in state.items() if k in ("policy", "iteration", "steps", "dims")}
            if self.prior is not None:
                light["discs"] = self.prior.discs.state_dict()
            ckpt.save_snapshot(self.run_dir, light, self.steps, self.cfg.keep_checkpoints)
        return ckpt.save_checkpoint(self.run_dir, self.cfg, state)
