"""Non-finite values (issue 18): the guarded optimiser step, the normaliser, the detectors and the stop rule."""

import numpy as np
import pytest
import torch
from torch import nn

from ampkit.errors import NonFiniteError
from ampkit.nn import RunningNormalizer, guarded_step
from ampkit.rl.config import PPOConfig
from ampkit.rl.policy import ActorCritic
from ampkit.rl.ppo import ppo_update
from ampkit.rl.storage import RolloutStorage
from ampkit.train.health import HealthCounter, bad_rows, nonfinite_entries, require_finite_state


def test_guarded_step_takes_a_finite_step_exactly_as_sgd():
    w = nn.Parameter(torch.tensor([1.0, -2.0]))
    opt = torch.optim.SGD([w], lr=0.1)
    loss = (w * torch.tensor([3.0, 4.0])).sum()  # gradient (3, 4)
    assert guarded_step(opt, loss, [w], None)
    assert torch.allclose(w.detach(), torch.tensor([1.0 - 0.3, -2.0 - 0.4]))


def test_guarded_step_clips_to_max_grad_norm():
    w = nn.Parameter(torch.zeros(2))
    opt = torch.optim.SGD([w], lr=1.0)
    assert guarded_step(opt, (w * torch.tensor([3.0, 4.0])).sum(), [w], 1.0)  # |g| = 5 -> clipped to 1
    assert torch.allclose(w.detach(), torch.tensor([-0.6, -0.8]), atol=1e-6)


@pytest.mark.parametrize("make_loss", [
    lambda w: (w * torch.tensor([float("nan"), 1.0])).sum(),  # non-finite loss
    lambda w: torch.sqrt(w - w.detach()).sum(),  # loss 0, gradient inf (d sqrt(x)/dx at 0)
])  # fmt: skip
def test_guarded_step_skips_nonfinite_loss_or_gradient_and_leaves_adam_untouched(make_loss):
    w = nn.Parameter(torch.tensor([1.0, 2.0]))
    opt = torch.optim.Adam([w], lr=0.1)
    assert not guarded_step(opt, make_loss(w), [w], None)
    assert torch.equal(w.detach(), torch.tensor([1.0, 2.0]))
    assert w.grad is None and not opt.state  # no moments were created
    assert guarded_step(opt, w.sum(), [w], None)  # the next finite step is taken: Adam's first step is lr*sign
    assert torch.allclose(w.detach(), torch.tensor([0.9, 1.9]), atol=1e-6)


def test_normalizer_leaves_out_nonfinite_rows():
    x = np.array([[1.0, 2.0], [3.0, 6.0], [np.nan, 0.0], [5.0, np.inf], [2.0, 1.0]])
    norm = RunningNormalizer(2)
    norm.update(torch.tensor(x))
    good = x[[0, 1, 4]]
    assert float(norm.count) == 3
    np.testing.assert_allclose(norm.mean.numpy(), good.mean(axis=0))
    np.testing.assert_allclose(norm.var.numpy(), good.var(axis=0))


def test_bad_rows_and_nonfinite_entries():
    obs = torch.zeros(4, 3)
    obs[1, 2] = float("nan")
    r = torch.tensor([0.0, 0.0, float("-inf"), 0.0])
    win = torch.zeros(4, 2, 2)
    win[3, 1, 0] = float("inf")
    assert bad_rows(obs, r, win).tolist() == [False, True, True, True]
    state = {"policy": {"w": torch.ones(2), "b": torch.tensor([0.0, float("nan")])}, "steps": 5,
             "opt": [{"m": torch.tensor([float("inf")])}], "ids": torch.tensor([1, 2])}  # fmt: skip
    assert nonfinite_entries(state) == ["policy.b", "opt.0.m"]
    with pytest.raises(NonFiniteError, match=r"run/checkpoint.pt: not written.*policy\.b, opt\.0\.m"):
        require_finite_state(state, "run/checkpoint.pt")
    require_finite_state({"policy": {"w": torch.ones(2)}}, "x")  # finite: no error


def _storage(obs_dim=3, act_dim=2, steps=8, envs=4):
    g = torch.Generator().manual_seed(0)
    st = RolloutStorage(steps, envs, obs_dim, act_dim, 1)
    st.obs.copy_(torch.randn(steps, envs, obs_dim, generator=g))
    st.actions.copy_(torch.randn(steps, envs, act_dim, generator=g))
    st.advantages = torch.randn(steps, envs, generator=g)
    st.returns = torch.randn(steps, envs, generator=g)
    return st


def test_ppo_skips_exactly_the_minibatch_holding_a_nan_observation():
    hp = PPOConfig(epochs=3, minibatches=4, actor_hidden=(8,), critic_hidden=(8,))
    torch.manual_seed(0)
    model = ActorCritic.from_config(hp, 3, 2)
    st = _storage()
    with torch.no_grad():
        st.log_probs.copy_(model.evaluate(st.obs.reshape(-1, 3), st.actions.reshape(-1, 2))[0].reshape(8, 4))
    st.obs[5, 2, 1] = float("nan")  # one sample: in exactly one of the 4 minibatches of each epoch
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    out = ppo_update(model, opt, st, hp, generator=torch.Generator().manual_seed(1))
    assert out["ppo/skipped_steps"] == 3.0 and out["ppo/steps"] == 9.0
    assert all(bool(torch.isfinite(p).all()) for p in model.parameters())
    assert np.isfinite([v for k, v in out.items()]).all()  # means over the steps taken


def test_health_counter_stops_after_max_skipped_iterations_and_on_nonfinite_weights():
    hc = HealthCounter(max_skipped_iterations=3)
    net = nn.Linear(2, 1)
    all_skipped = {"ppo/steps": 0.0, "ppo/skipped_steps": 16.0}
    hc.check_update(0, all_skipped, {"policy": net})
    hc.check_update(1, all_skipped, {"policy": net})
    hc.check_update(2, {"ppo/steps": 1.0, "ppo/skipped_steps": 15.0}, {"policy": net})  # one step taken: resets
    hc.check_update(3, all_skipped, {"policy": net})
    hc.check_update(4, all_skipped, {"policy": net})
    with pytest.raises(NonFiniteError, match="iteration 5: every PPO step of the last 3 iterations"):
        hc.check_update(5, all_skipped, {"policy": net})
    with torch.no_grad():
        net.bias.fill_(float("nan"))
    with pytest.raises(NonFiniteError, match=r"iteration 7: the discriminator's weights became NaN or inf \(bias\)"):
        hc.check_update(7, {}, {"discriminator": net})
    hc.add("nonfinite_envs", 2)
    hc.add("nonfinite_envs", 1)
    hc.add("sim_resets", 0)  # zero adds nothing
    assert hc.take() == {"health/nonfinite_envs": 3.0}
    assert hc.take() == {}
