"""``overlap_updates``: the discriminator updates in a thread beside PPO (issue 14).

The style rewards come from the discriminator as it was before the iteration's update; the run
stays deterministic and resumes exactly; the default order is unchanged.
"""

import copy

import pytest
import torch

from ampkit.adversarial.rewards import combine_rewards, style_reward
from ampkit.errors import ConfigError
from ampkit.train.distributed import Ranks
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer
from overlap_runs import SMALL, straight_again_resumed
from overlap_runs import params as _params


@pytest.mark.parametrize("overlap", [True, False])
def test_style_rewards_come_from_the_discriminator_before_or_after_its_update(overlap):
    t = Trainer(make_config("toy-style", steps=32 * 16 * 4, seed=2, overlap_updates=overlap, **SMALL))
    t.iterate()  # fill the replay buffer, move the discriminator off its initialisation
    before = copy.deepcopy(t.prior.discs["0"])
    t.iterate()
    after = t.prior.discs["0"]
    st, a = t.storage, t.cfg.amp
    fake = st.amp_obs.reshape(-1, st.amp_obs.shape[-1])
    with torch.no_grad():
        old = style_reward(before(fake), a.reward_kind, a.reward_scale).reshape(st.rewards.shape)
        new = style_reward(after(fake), a.reward_kind, a.reward_scale).reshape(st.rewards.shape)
    assert not torch.allclose(old, new)  # the update changed the discriminator's judgement
    used = old if overlap else new
    torch.testing.assert_close(st.rewards, combine_rewards(st.task_rewards, used, a.w_task, a.w_style))


def test_overlapped_runs_are_deterministic_and_resume_exactly(tmp_path):
    straight, again, resumed = straight_again_resumed(tmp_path, 4, 2, seed=4, overlap_updates=True)
    for x, y, z in zip(_params(straight), _params(again), _params(resumed), strict=True):
        assert torch.equal(x, y) and torch.equal(x, z)


def test_overlap_refuses_several_ranks():
    cfg = make_config("toy-style", steps=32 * 16, seed=0, overlap_updates=True, **SMALL)
    with pytest.raises(ConfigError, match="overlap_updates: one process only"):
        Trainer(cfg, ranks=Ranks(0, 2))
