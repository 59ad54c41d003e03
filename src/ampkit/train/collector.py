"""Rollout collection, and the background thread that lets the next rollout simulate during an update.

:func:`collect_rollout` steps the environments ``rollout_steps`` times with a policy and writes the
transitions into a :class:`~ampkit.rl.storage.RolloutStorage`; the trainer calls it in its own thread,
or (``TrainConfig.overlap_rollout``) in a :class:`Background` thread with a copy of the policy taken
before the update, while the discriminator and PPO update on the previous rollout.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import torch

from ampkit.envs import VecEnv
from ampkit.rl.policy import ActorCritic
from ampkit.rl.storage import RolloutStorage
from ampkit.train.health import HealthCounter, bad_rows, reset_broken
from ampkit.train.rollout import add_step_means

T = TypeVar("T")


@dataclass
class Episodes:
    """The running task return and length of every environment's current episode."""

    ret: torch.Tensor
    """``[N]`` task reward summed since the episode began."""
    length: torch.Tensor
    """``[N]`` steps since the episode began."""


@torch.no_grad()
def collect_rollout(
    policy: ActorCritic,
    env: VecEnv,
    obs: torch.Tensor,
    storage: RolloutStorage,
    style_ids: torch.Tensor,
    episodes: Episodes,
    gen: torch.Generator,
    health: HealthCounter,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Step ``env`` ``storage.num_steps`` times from observations ``obs [N, O]`` with ``policy``'s sampled actions.

    Fills ``storage`` (cleared first) and ``style_ids [S, N]`` (where the env reports them), updates
    ``episodes`` in place, repairs non-finite rows (counted in ``health``) and draws actions from ``gen``.

    Returns:
        ``(observations after the last step [N, O], statistics)``: ``reward/task``, the env's per-step
        means (``safety/*``, ``task/speed_along``) and, where an episode ended, ``episode/task_return`` and
        ``episode/length``.
    """
    st = storage
    st.clear()
    finished_r: list[torch.Tensor] = []
    finished_l: list[torch.Tensor] = []
    logged: dict[str, float] = {}  # per-step means the env reports (safety/*, task/*), summed over the rollout
    last = st.num_steps - 1
    ended, ended_values = torch.zeros(st.num_envs, dtype=torch.bool), torch.zeros(st.num_envs)
    for t in range(st.num_steps):
        actions, log_probs, values = policy.act(obs, generator=gen)
        if t > 0:  # V(s_t+1) of the previous step is this step's value where no episode ended between
            st.next_values[t - 1] = torch.where(ended, ended_values, values)
        next_obs, task_r, dones, extras = env.step(actions)
        amp_obs, terminal_obs, time_outs = extras["amp_obs"], extras["terminal_obs"], extras["time_outs"]
        bad = bad_rows(next_obs, task_r, amp_obs, terminal_obs)
        if bad.any():
            next_obs, task_r, amp_obs, terminal_obs = reset_broken(
                env, bad, (next_obs, task_r, amp_obs, terminal_obs), health
            )
            dones, time_outs = dones | bad, time_outs & ~bad  # ended as a termination: no bootstrap
        if "sim_failed" in extras:
            health.add("sim_resets", int(extras["sim_failed"].sum()))
        if "style_ids" in extras:
            style_ids[t] = extras["style_ids"]
        add_step_means(logged, extras)
        # V of the state each step ended in: the critic runs on the ended episodes' terminal observations now,
        # on the others' next observations at the next step's act (and on every one after the last step)
        ended, ended_values = dones, torch.zeros_like(values)
        if t == last:
            ended_values = policy.value(terminal_obs)
        elif bool(dones.any()):
            ended_values[dones] = policy.value(terminal_obs[dones])
        terminated = dones & ~time_outs
        st.add(
            obs=obs, actions=actions, log_probs=log_probs, values=values, next_values=ended_values,
            task_rewards=task_r, terminated=terminated, dones=dones, amp_obs=amp_obs,
        )  # fmt: skip
        episodes.ret += task_r
        episodes.length += 1
        finished_r.append(episodes.ret[dones])
        finished_l.append(episodes.length[dones])
        episodes.ret[dones] = 0.0
        episodes.length[dones] = 0.0
        obs = next_obs
    out = {"reward/task": float(st.task_rewards.mean()), **{k: v / st.num_steps for k, v in logged.items()}}
    r, ln = torch.cat(finished_r), torch.cat(finished_l)
    if r.numel():
        out["episode/task_return"] = float(r.mean())
        out["episode/length"] = float(ln.mean())
    return obs, out


class Background(Generic[T]):
    """``fn()`` running in a thread of its own from construction; :meth:`join` gives its result or its error."""

    def __init__(self, fn: Callable[[], T], name: str) -> None:
        """Start ``fn`` in a daemon thread called ``name``."""
        self._out: dict[str, Any] = {}

        def run() -> None:
            try:
                self._out["result"] = fn()
            except BaseException as e:  # raised again in the joining thread
                self._out["error"] = e

        self._thread = threading.Thread(target=run, name=name, daemon=True)
        self._thread.start()

    def join(self) -> T:
        """Wait for ``fn``; its result, or its exception raised here."""
        self._thread.join()
        if "error" in self._out:
            raise self._out["error"]
        result: T = self._out["result"]
        return result


class Prefetch:
    """The next rollout, collected in a :class:`Background` thread by a copy of the policy (``overlap_rollout``).

    It owns a second rollout storage (and style-id buffer) for the background rollout to write; at
    :meth:`join` the filled one is handed over and the caller's becomes the next one to write.
    """

    def __init__(self, storage: RolloutStorage, style_ids: torch.Tensor, actor: ActorCritic, max_skipped: int) -> None:
        """A prefetcher writing first into ``storage`` and ``style_ids [S, N]``.

        ``actor`` is a policy of the trainer's sizes, given the trainer's weights at each :meth:`start`.
        """
        self.spare = (storage, style_ids)
        self.actor = actor
        self.max_skipped = max_skipped
        self._job: Background[tuple[torch.Tensor, dict[str, float], HealthCounter]] | None = None

    @property
    def running(self) -> bool:
        """Whether a background rollout is under way (started and not joined)."""
        return self._job is not None

    def start(
        self, policy: ActorCritic, env: VecEnv, obs: torch.Tensor, episodes: Episodes, gen: torch.Generator
    ) -> None:
        """Collect the next rollout from ``obs`` in the background, acting with a copy of ``policy`` as it is now."""
        self.actor.load_state_dict(policy.state_dict())
        health = HealthCounter(self.max_skipped)
        storage, ids = self.spare

        def job() -> tuple[torch.Tensor, dict[str, float], HealthCounter]:
            next_obs, out = collect_rollout(self.actor, env, obs, storage, ids, episodes, gen, health)
            return next_obs, out, health

        self._job = Background(job, "ampkit-rollout")

    def join(
        self, current: tuple[RolloutStorage, torch.Tensor]
    ) -> tuple[torch.Tensor, dict[str, float], HealthCounter, tuple[RolloutStorage, torch.Tensor]]:
        """Wait for the rollout: ``(observations after it, its statistics, its repairs, (storage, style ids))``.

        ``current`` (the storage trained on so far) becomes the one the next background rollout writes.
        The rollout's own error, if any, is raised here.
        """
        assert self._job is not None, "join() without start()"
        job, self._job = self._job, None
        obs, out, health = job.join()
        filled, self.spare = self.spare, current
        return obs, out, health, filled


def ready_state(storage: RolloutStorage, style_ids: torch.Tensor, stats: dict[str, float],
                health: HealthCounter) -> dict[str, Any]:  # fmt: skip
    """A collected rollout not yet trained on, for a checkpoint (``overlap_rollout``: a save while it ran).

    The storage's tensors, the commands, its statistics and the health counts that come with it.
    """
    tensors = {k: v.clone() for k, v in vars(storage).items() if isinstance(v, torch.Tensor)}
    return {"storage": tensors, "step": storage.step, "style_ids": style_ids.clone(), "stats": dict(stats),
            "health": dict(health.counts)}  # fmt: skip


def load_ready(storage: RolloutStorage, style_ids: torch.Tensor, health: HealthCounter,
               state: dict[str, Any]) -> dict[str, float]:  # fmt: skip
    """Put :func:`ready_state`'s rollout back into ``storage`` and ``style_ids [T, N]``; returns its statistics."""
    for k, v in state["storage"].items():
        getattr(storage, k).copy_(v)
    storage.step = int(state["step"])
    style_ids.copy_(state["style_ids"])
    health.counts = dict(state["health"])
    return dict(state["stats"])
