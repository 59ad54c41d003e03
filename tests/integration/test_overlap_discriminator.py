"""``overlap_discriminator``: the discriminator's update on a rollout runs beside the next rollout (issue 14).

The rollout stays on-policy; its style rewards come from the discriminator trained through the previous
rollout; the update works on a copy of that rollout's windows, in another thread; a checkpoint runs a
deferred update at once, so a resumed run continues bit for bit; seeded runs repeat.
"""

import copy
import threading

import pytest
import torch

from ampkit.adversarial.rewards import combine_rewards, style_reward
from ampkit.errors import ConfigError
from ampkit.train.deferred_disc import DeferredDiscUpdate
from ampkit.train.distributed import Ranks
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer
from overlap_runs import SMALL, straight_again_resumed
from overlap_runs import params as _params


def _windows(t: Trainer) -> torch.Tensor:
    return t.storage.amp_obs.reshape(-1, t.storage.amp_obs.shape[-1]).clone()


def test_deferred_update_gets_a_copy_runs_in_another_thread_and_hands_its_statistics_out_once():
    seen: list[tuple[torch.Tensor, str]] = []

    def update(w: torch.Tensor, ids: torch.Tensor) -> dict[str, float]:
        seen.append((w, threading.current_thread().name))
        return {"disc/loss": float(w.sum()), "ids": float(ids.sum())}

    d = DeferredDiscUpdate(update)
    assert d.beside(lambda: {"x": 1.0}) == {"x": 1.0}  # nothing deferred: the work alone
    w, ids = torch.ones(4, 3), torch.tensor([0, 1, 1, 0])
    d.defer(w, ids)
    with pytest.raises(RuntimeError, match="already waiting"):
        d.defer(w, ids)
    w.mul_(5.0)  # the next rollout rewrites the storage and the commands: the update keeps what was deferred
    ids.fill_(2)
    worker: list[str] = []
    out = d.beside(lambda: worker.append(threading.current_thread().name) or {"x": 2.0})
    assert out == {"x": 2.0, "disc/loss": 12.0, "ids": 2.0}
    assert seen[0][1] == "ampkit-discriminator" and worker == [threading.current_thread().name]
    assert d.take() == {} and not d.pending
    d.defer(torch.full((2, 2), 2.0), torch.zeros(2, dtype=torch.long))
    d.flush()  # a checkpoint: run now, in this thread
    assert seen[-1][1] == threading.current_thread().name and not d.pending
    assert d.take() == {"disc/loss": 8.0, "ids": 0.0} and d.take() == {}


def test_an_error_in_the_deferred_update_reaches_the_trainers_thread():
    def update(w: torch.Tensor, ids: torch.Tensor) -> dict[str, float]:
        raise FloatingPointError("disc blew up")

    d = DeferredDiscUpdate(update)
    d.defer(torch.zeros(1, 1), torch.zeros(1, dtype=torch.long))
    with pytest.raises(FloatingPointError, match="disc blew up"):
        d.beside(lambda: {})


def test_a_multi_style_deferred_update_pairs_each_window_with_its_own_rollouts_commands():
    t = Trainer(make_config("toy-multistyle", steps=32 * 16 * 4, seed=2, overlap_discriminator=True, **SMALL))
    calls: list[torch.Tensor] = []
    update = t.prior.update

    def recorded(sample_real, fake, style_ids, *args):
        calls.append(style_ids.clone())
        return update(sample_real, fake, style_ids, *args)

    t.prior.update = recorded
    made: list[torch.Tensor] = []
    for _ in range(3):
        t.iterate()
        made.append(t.style_ids.reshape(-1).clone())  # rollout k's commands, as its windows were made
    # the update beside rollout k + 1 works on rollout k's windows with rollout k's commands
    assert len(calls) == 2 and torch.equal(calls[0], made[0]) and torch.equal(calls[1], made[1])
    assert not torch.equal(made[0], made[1])  # commands change between rollouts: a mix-up would show


def test_rewards_come_from_the_discriminator_trained_through_the_last_rollout_and_the_policy_acts_on_policy():
    t = Trainer(make_config("toy-style", steps=32 * 16 * 4, seed=2, overlap_discriminator=True, **SMALL))
    t.iterate()
    t.iterate()  # the discriminator now holds rollout 1's update; rollout 2's waits
    first = _windows(t)
    policy = copy.deepcopy(t.policy)
    disc = copy.deepcopy(t.prior.discs["0"])
    assert t.deferred is not None and t.deferred.pending
    t.iterate()  # rollout 3 simulates beside the update on rollout 2's windows
    st, a = t.storage, t.cfg.amp
    fake = st.amp_obs.reshape(-1, st.amp_obs.shape[-1])
    assert not torch.equal(fake, first)
    with torch.no_grad():
        stale = style_reward(disc(fake), a.reward_kind, a.reward_scale).reshape(st.rewards.shape)
        used = style_reward(t.prior.discs["0"](fake), a.reward_kind, a.reward_scale).reshape(st.rewards.shape)
        log_probs = policy.distribution(st.obs.reshape(-1, st.obs.shape[-1])).log_prob(st.actions.reshape(-1, 2))
    assert not torch.allclose(stale, used)  # the update beside the rollout moved the discriminator
    torch.testing.assert_close(st.rewards, combine_rewards(st.task_rewards, used, a.w_task, a.w_style))
    t.deferred.flush()  # the update on rollout 3's own windows comes after its rewards (default order: before)
    with torch.no_grad():
        own = style_reward(t.prior.discs["0"](fake), a.reward_kind, a.reward_scale).reshape(st.rewards.shape)
    assert not torch.allclose(own, used)
    # rollout 3 was collected by the policy as iteration 2 left it (no lag): its log-probs are that policy's
    torch.testing.assert_close(st.log_probs.reshape(-1), log_probs.sum(-1))


def test_runs_are_deterministic_and_resume_exactly_across_a_checkpoint_with_a_deferred_update(tmp_path):
    # the halfway run's final checkpoint flushes rollout 2's update
    straight, again, resumed = straight_again_resumed(tmp_path, 5, 2, seed=4, overlap_discriminator=True)
    default = Trainer(make_config("toy-style", steps=32 * 16 * 5, seed=4, **SMALL))
    default.train(progress=False)
    for x, y, z in zip(_params(straight), _params(again), _params(resumed), strict=True):
        assert torch.equal(x, y) and torch.equal(x, z)
    assert any(not torch.equal(x, d) for x, d in zip(_params(straight), _params(default), strict=True))


def test_a_character_run_with_its_reference_bank_repeats_bit_for_bit():
    # the deferred update refreshes the reference bank (forward kinematics of the clips) while the
    # environments step: a race between the two would show as two seeded runs that differ
    bank = {"amp.reference_bank": 2048, "amp.reference_bank_slices": 4}
    cfg = make_config("humanoid-imitate", steps=16 * 8 * 3, seed=1, overlap_discriminator=True, num_envs=16,
                      rollout_steps=8, update_threads=1, **bank)  # fmt: skip
    runs = [Trainer(cfg) for _ in range(2)]
    for t in runs:
        t.train(progress=False)
    for x, y in zip(_params(runs[0]), _params(runs[1]), strict=True):
        assert torch.equal(x, y)


def test_refuses_several_ranks_and_the_other_overlaps():
    cfg = make_config("toy-style", steps=32 * 16, seed=0, overlap_discriminator=True, **SMALL)
    with pytest.raises(ConfigError, match="overlap_discriminator: one process only"):
        Trainer(cfg, ranks=Ranks(0, 2))
    for other in ("overlap_updates", "overlap_rollout"):
        with pytest.raises(ConfigError, match=f"overlap_discriminator.*{other}"):
            make_config("toy-style", steps=32 * 16, overlap_discriminator=True, **{other: True})


def test_a_resumed_run_logs_the_flushed_updates_statistics_as_the_straight_run_does(tmp_path):
    # the checkpoint's flush ran rollout 2's update; its statistics (logged with iteration 3 in a straight run)
    # were not in the checkpoint, so the resumed run's log had no disc/* values at that iteration
    import json

    cfg = make_config("toy-style", steps=32 * 16 * 4, seed=4, overlap_discriminator=True, **SMALL)
    Trainer(cfg, tmp_path / "straight").train(progress=False)
    half = make_config("toy-style", steps=32 * 16 * 2, seed=4, overlap_discriminator=True, **SMALL)
    Trainer(half, tmp_path / "run").train(progress=False)
    Trainer.resume(tmp_path / "run", total_steps=32 * 16 * 4).train(progress=False)

    def disc(run):
        lines = [json.loads(x) for x in (tmp_path / run / "metrics.jsonl").read_text().splitlines()]
        return [{k: v for k, v in x.items() if k.startswith("disc/")} for x in lines]

    straight, resumed = disc("straight"), disc("run")
    assert len(straight) == len(resumed) == 4 and all(straight[1:])  # iteration 0 has none yet (deferred)
    assert straight == resumed
