"""trainer_profile's CPU accounting: the ceiling that the work per step puts on the fraction of the physics limit."""

import time

import pytest

from bench_modules import benchmark_module


@pytest.fixture(scope="module")
def profile_mod():
    return benchmark_module("trainer_profile")


def test_core_ceiling_by_hand(profile_mod) -> None:
    # limit 4096 env-steps/s on 2 cores = 2048/s on one: 4096 steps need 2 core-seconds of physics;
    # 4 core-seconds of work in all take at least 2 s on 2 cores, i.e. 2048 steps/s = half the limit
    ideal, ceiling = profile_mod.core_ceiling(4096, 4.0, 4096.0, 2)
    assert ideal == pytest.approx(2.0)
    assert ceiling == pytest.approx(0.5)
    # all work is ideal physics: the ceiling is the limit itself
    assert profile_mod.core_ceiling(1000, 0.5, 4000.0, 2) == pytest.approx((0.5, 1.0))


def test_timed_keeps_wall_and_cpu_apart(profile_mod) -> None:
    for d in (profile_mod.SPENT, profile_mod.CPU, profile_mod.CALLS):
        d.clear()
    sleep = profile_mod.timed("nap", time.sleep)
    sleep(0.05)
    sleep(0.05)
    assert profile_mod.CALLS["nap"] == 2
    assert profile_mod.SPENT["nap"] >= 0.1
    assert profile_mod.CPU["nap"] < 0.5 * profile_mod.SPENT["nap"]  # a sleeping process burns no CPU


def test_the_rollouts_policy_calls_are_counted_once(profile_mod, tmp_path) -> None:
    from contextlib import ExitStack

    from ampkit.train.recipes import make_config
    from ampkit.train.trainer import Trainer

    small = {"num_envs": 16, "rollout_steps": 4, "threads": 1, "eval_every": 0, "ppo.minibatches": 2,
             "ppo.epochs": 1, "ppo.actor_hidden": (32,), "ppo.critic_hidden": (32,), "amp.hidden": (32,)}  # fmt: skip
    tr = Trainer(make_config("humanoid-imitate", steps=2 * 16 * 4, seed=0, **small), tmp_path)
    ended: list[bool] = []
    step = tr.env.step

    def recording(actions):
        out = step(actions)
        ended.append(bool(out[2].any()))
        return out

    tr.env.step = recording
    for d in (profile_mod.SPENT, profile_mod.CPU, profile_mod.CALLS):
        d.clear()
    with ExitStack() as stack:
        profile_mod.instrument(tr, stack)
        tr.train(progress=False)
    assert len(ended) == 8 and profile_mod.CALLS["policy.act"] == 8  # 2 iterations x 4 steps
    # the critic on terminal observations: after each iteration's last step, and after an earlier step where an
    # episode ended; not the critic pass inside act, nor PPO's 2 minibatches x 2 iterations
    assert profile_mod.CALLS["policy.value"] == 2 + sum(e for i, e in enumerate(ended) if i % 4 != 3)
