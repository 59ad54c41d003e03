"""``overlap_rollout``: the next rollout simulates in a thread while the updates run (issue 14).

The rollout trained on at iteration k + 1 was collected by the policy of before iteration k's update
(one iteration of lag), the run stays deterministic, scheduled checkpoints resume exactly, and the
default order is unchanged.
"""

import copy

import pytest
import torch

from ampkit.errors import ConfigError
from ampkit.train.distributed import Ranks
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer
from overlap_runs import SMALL, straight_again_resumed
from overlap_runs import params as _params


def _log_probs(policy, st) -> torch.Tensor:
    with torch.no_grad():
        return policy.evaluate(st.obs.reshape(-1, st.obs.shape[-1]), st.actions.reshape(-1, st.actions.shape[-1]))[0]


def test_the_next_rollout_is_collected_by_the_policy_before_the_update():
    t = Trainer(make_config("toy-style", steps=32 * 16 * 8, seed=2, overlap_rollout=True, **SMALL))
    t.iterate()  # collects in this thread, then starts rollout 2 with the policy as it was then
    before = copy.deepcopy(t.policy)  # the policy after iteration 1's update
    t.iterate()  # trains on rollout 2; rollout 3 starts with `before`
    t.drain()
    st = t.storage  # rollout 3
    assert t.steps == 3 * 32 * 16 and t.iteration == 2
    stored = st.log_probs.reshape(-1)
    torch.testing.assert_close(_log_probs(before, st), stored, rtol=1e-5, atol=1e-5)  # behaviour policy: `before`
    assert (_log_probs(t.policy, st) - stored).abs().max() > 1e-3  # not the policy updated since


def test_overlapped_runs_are_deterministic_and_resume_exactly(tmp_path):
    straight, again, resumed = straight_again_resumed(tmp_path, 6, 3, seed=4, overlap_rollout=True, checkpoint_every=3)
    plain = Trainer(make_config("toy-style", steps=32 * 16 * 6, seed=4, **SMALL, checkpoint_every=3))
    plain.train(progress=False)
    for x, y, z in zip(_params(straight), _params(again), _params(resumed), strict=True):
        assert torch.equal(x, y) and torch.equal(x, z)
    assert straight.steps == plain.steps == 6 * 32 * 16
    assert any(not torch.equal(x, w) for x, w in zip(_params(straight), _params(plain), strict=True))  # lagged


def test_a_failing_update_stops_the_background_rollout(monkeypatch):
    t = Trainer(make_config("toy-style", steps=32 * 16 * 8, seed=0, overlap_rollout=True, **SMALL))
    t.iterate()

    def boom() -> dict[str, float]:
        raise RuntimeError("update failed")

    monkeypatch.setattr(t, "update_policy", boom)
    with pytest.raises(RuntimeError, match="update failed"):
        t.iterate()
    assert not t.prefetching  # joined: no thread is left stepping the environment


def test_overlap_rollout_refuses_several_ranks():
    cfg = make_config("toy-style", steps=32 * 16, seed=0, overlap_rollout=True, **SMALL)
    with pytest.raises(ConfigError, match="overlap_rollout: one process only"):
        Trainer(cfg, ranks=Ranks(0, 2))


def test_update_threads_apply_to_the_updates_alone():
    """``update_threads``: the updates run on 2 torch threads, the rollout on ``threads``; still deterministic."""
    seen: dict[str, set[int]] = {"rollout": set(), "update": set()}

    def watched(cfg):
        t = Trainer(cfg)
        step, update = t.env.step, t.update_policy

        def env_step(actions):
            seen["rollout"].add(torch.get_num_threads())
            return step(actions)

        def update_policy():
            seen["update"].add(torch.get_num_threads())
            return update()

        t.env.step, t.update_policy = env_step, update_policy
        return t

    cfg = make_config("toy-style", steps=32 * 16 * 3, seed=5, update_threads=2, **SMALL)
    a, b = watched(cfg), watched(cfg)
    a.train(progress=False)
    b.train(progress=False)
    assert seen == {"rollout": {1}, "update": {2}} and torch.get_num_threads() == 1
    for x, y in zip(_params(a), _params(b), strict=True):
        assert torch.equal(x, y)
    # beside a background rollout the updates keep one thread (the rollout's physics needs the other core)
    seen.update(rollout=set(), update=set())
    watched(make_config("toy-style", steps=32 * 16 * 3, seed=5, update_threads=2, overlap_rollout=True,
                        checkpoint_every=10, **SMALL)).train(progress=False)  # fmt: skip
    assert seen["update"] == {1, 2}  # 1 while rollout 2 simulates beside it, 2 on the last iteration (none)
    with pytest.raises(ConfigError, match="update_threads"):
        make_config("toy-style", update_threads=0)


def test_two_updates_side_by_side_take_one_thread_each():
    # overlap_updates ran PPO and the discriminator's thread at update_threads each: 2 x 2 threads on 2 cores
    seen: dict[str, set[int]] = {"disc": set(), "ppo": set()}
    t = Trainer(make_config("toy-style", steps=32 * 16 * 2, seed=5, update_threads=2, overlap_updates=True, **SMALL))
    disc, ppo = t.update_discriminator, t.update_policy

    def update_discriminator(*a, **k):
        seen["disc"].add(torch.get_num_threads())  # asked in the discriminator's own thread
        return disc(*a, **k)

    def update_policy():
        seen["ppo"].add(torch.get_num_threads())
        return ppo()

    t.update_discriminator, t.update_policy = update_discriminator, update_policy
    t.train(progress=False)
    assert seen == {"disc": {1}, "ppo": {1}} and torch.get_num_threads() == 1


def test_an_interrupt_while_the_next_rollout_runs_saves_it_and_resumes_exactly(tmp_path):
    # Ctrl-C or SIGTERM during iteration 2's update, with rollout 3 collecting in the background: the save
    # waited for rollout 3 but did not keep it, so the resumed run collected another one with the updated policy
    cfg = make_config("toy-style", steps=32 * 16 * 6, seed=4, overlap_rollout=True, checkpoint_every=50, **SMALL)
    straight = Trainer(cfg)
    straight.train(progress=False)
    cut = Trainer(cfg, tmp_path / "run")
    update = cut.update_policy

    def interrupted():
        if cut.iteration == 2:
            assert cut.prefetching  # rollout 3 runs in the background now
            cut._stop = True  # what the Ctrl-C / SIGTERM handler sets
        return update()

    cut.update_policy = interrupted
    cut.train(progress=False)
    assert cut.iteration == 3 and cut.steps == 4 * 32 * 16  # rollout 3 collected, not trained on
    resumed = Trainer.resume(tmp_path / "run")
    assert resumed.iteration == 3 and resumed.steps == 4 * 32 * 16
    resumed.train(progress=False)
    assert resumed.steps == straight.steps == 6 * 32 * 16
    for x, y in zip(_params(straight), _params(resumed), strict=True):
        assert torch.equal(x, y)
