import math

import pytest
import torch

from ampkit.rl.config import PPOConfig
from ampkit.rl.policy import ActorCritic, gaussian_entropy
from ampkit.rl.ppo import adapt_learning_rate, ppo_loss, ppo_update
from ampkit.rl.storage import RolloutStorage


def _loss(ratio, adv, **kw):
    lp = torch.log(torch.tensor(ratio))
    z = torch.zeros(len(ratio))
    return ppo_loss(lp, z, torch.tensor(adv), z, z, z, z, **kw)


def test_clipped_surrogate_on_constructed_ratios():
    ratios = [0.5, 1.0, 1.5, 0.5, 1.5, 1.1]
    adv = [1.0, 1.0, 1.0, -1.0, -1.0, 2.0]
    # min(r A, clip(r, 0.8, 1.2) A): 0.5, 1.0, 1.2, -0.8, -1.5, 2.2
    want = -(0.5 + 1.0 + 1.2 - 0.8 - 1.5 + 2.2) / 6
    total, parts = _loss(ratios, adv, clip=0.2, value_coef=0.0)
    assert abs(parts["policy"].item() - want) < 1e-6
    assert abs(total.item() - want) < 1e-6
    assert abs(parts["clip_frac"].item() - 4 / 6) < 1e-6


def test_clipped_ratio_has_no_gradient():
    lp = torch.log(torch.tensor([1.5, 0.9])).requires_grad_(True)
    z = torch.zeros(2)
    total, _ = ppo_loss(lp, z, torch.tensor([1.0, 1.0]), z, z, z, z, clip=0.2, value_coef=0.0)
    total.backward()
    # d/dlp of -(r A)/2 = -r/2 for the unclipped one; zero for the clipped one
    assert lp.grad[0].item() == 0.0
    assert abs(lp.grad[1].item() + 0.45) < 1e-6


def test_value_clipping():
    z = torch.zeros(2)
    values = torch.tensor([1.0, 0.1])
    old = torch.tensor([0.0, 0.0])
    ret = torch.tensor([1.0, 1.0])
    _, clipped = ppo_loss(z, z, z, values, old, ret, z, value_clip=0.2)
    # sample 0: max((1-1)^2, (0.2-1)^2) = 0.64 ; sample 1: max(0.81, 0.81) = 0.81
    assert abs(clipped["value"].item() - (0.64 + 0.81) / 2) < 1e-6
    _, plain = ppo_loss(z, z, z, values, old, ret, z, value_clip=None)
    assert abs(plain["value"].item() - (0.0 + 0.81) / 2) < 1e-6


def test_entropy_bonus_and_total():
    z = torch.zeros(2)
    total, parts = ppo_loss(
        z,
        z,
        z,
        torch.tensor([1.0, 1.0]),
        z,
        z,
        torch.tensor([2.0, 4.0]),
        value_clip=None,
        value_coef=0.5,
        entropy_coef=0.1,
    )
    assert abs(parts["entropy"].item() - 3.0) < 1e-6
    assert abs(total.item() - (0.0 + 0.5 * 1.0 - 0.1 * 3.0)) < 1e-6


def test_gaussian_entropy_matches_torch():
    ls = torch.tensor([-1.0, 0.3])
    want = torch.distributions.Normal(torch.zeros(2), ls.exp()).entropy().sum()
    assert abs(gaussian_entropy(ls).item() - want.item()) < 1e-6
    assert abs(gaussian_entropy(torch.zeros(1)).item() - 0.5 * (1 + math.log(2 * math.pi))) < 1e-6


def test_kl_adaptive_lr():
    assert adapt_learning_rate(1e-3, kl=0.05, target_kl=0.01) == 1e-3 / 1.5
    assert adapt_learning_rate(1e-3, kl=0.001, target_kl=0.01) == 1e-3 * 1.5
    assert adapt_learning_rate(1e-3, kl=0.01, target_kl=0.01) == 1e-3
    assert adapt_learning_rate(1e-5, kl=1.0, target_kl=0.01) == 1e-5
    assert adapt_learning_rate(5e-6, kl=0.05, target_kl=0.01) == 5e-6  # below the floor: the KL is high, not raised
    assert adapt_learning_rate(5e-2, kl=0.001, target_kl=0.01) == 5e-2  # above the ceiling: the KL is low, not cut
    assert adapt_learning_rate(5e-2, kl=0.05, target_kl=0.01) == 5e-2 / 1.5


def _filled_storage(model, T=8, N=16, seed=0):
    g = torch.Generator().manual_seed(seed)
    st = RolloutStorage(T, N, 3, 2, 4)
    for _ in range(T):
        obs = torch.randn(N, 3, generator=g)
        with torch.no_grad():
            a, lp, v = model.act(obs, generator=g)
        st.add(
            obs=obs,
            actions=a,
            log_probs=lp,
            values=v,
            next_values=v,
            task_rewards=torch.zeros(N),
            rewards=torch.zeros(N),
            terminated=torch.zeros(N, dtype=torch.bool),
            dones=torch.zeros(N, dtype=torch.bool),
            amp_obs=torch.zeros(N, 4),
        )
    # advantage = +1 for actions with a[:, 0] > mean: PPO should make such actions more likely.
    st.advantages = torch.where(st.actions[..., 0] > 0, 1.0, -1.0)
    st.returns = st.values + 1.0
    return st


def test_ppo_update_starts_at_ratio_one_and_improves_surrogate():
    torch.manual_seed(0)
    model = ActorCritic(3, 2, (16,), (16,), init_log_std=0.0)
    st = _filled_storage(model)
    hp = PPOConfig(
        epochs=1,
        minibatches=1,
        clip=0.2,
        value_clip=0.2,
        value_coef=1.0,
        entropy_coef=0.0,
        max_grad_norm=1.0,
        target_kl=None,
    )
    with torch.no_grad():
        lp, _, _ = model.evaluate(st.obs.reshape(-1, 3), st.actions.reshape(-1, 2))
    assert torch.allclose(lp, st.log_probs.reshape(-1), atol=1e-6)
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    before = model.actor(model.obs_norm(st.obs.reshape(-1, 3)))[:, 0].mean().item()
    for _ in range(5):
        ppo_update(model, opt, st, hp)
    after = model.actor(model.obs_norm(st.obs.reshape(-1, 3)))[:, 0].mean().item()
    assert after > before + 0.05


def test_grad_clipping_bounds_update():
    torch.manual_seed(0)
    model = ActorCritic(3, 2, (16,), (16,))
    st = _filled_storage(model)
    st.returns = st.values + 1e4  # huge value error -> huge gradient
    hp = PPOConfig(epochs=1, minibatches=1, value_clip=None, value_coef=1.0, entropy_coef=0.0, max_grad_norm=0.5)
    opt = torch.optim.SGD(model.parameters(), lr=1.0)
    before = torch.cat([p.detach().flatten().clone() for p in model.parameters()])
    ppo_update(model, opt, st, hp)
    after = torch.cat([p.detach().flatten() for p in model.parameters()])
    assert (after - before).norm().item() <= 0.5 + 1e-4


def test_ppo_update_with_target_kl_adapts_lr():
    torch.manual_seed(0)
    model = ActorCritic(3, 2, (16,), (16,), init_log_std=0.0)
    st = _filled_storage(model)
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    hp = PPOConfig(
        epochs=2,
        minibatches=2,
        clip=0.2,
        value_clip=0.2,
        value_coef=1.0,
        entropy_coef=0.0,
        max_grad_norm=1.0,
        target_kl=1e-8,
    )  # any step overshoots this KL
    stats = ppo_update(model, opt, st, hp)
    assert stats["ppo/lr"] < 1e-2


@pytest.mark.parametrize("minibatches", [1, 2])
def test_target_kl_judges_only_after_a_step_was_taken(minibatches):
    # the first minibatch's KL is measured before any step: 0 whatever the target, so it must not raise the rate
    torch.manual_seed(0)
    model = ActorCritic(3, 2, (16,), (16,), init_log_std=0.0)
    st = _filled_storage(model)
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    hp = PPOConfig(epochs=1, minibatches=minibatches, entropy_coef=0.0, target_kl=1e-14)  # any step overshoots
    stats = ppo_update(model, opt, st, hp)
    if minibatches == 1:
        assert stats["ppo/approx_kl"] == 0.0  # measured at the data's own policy: ratio exactly 1
    # one minibatch: no judgement (1.5e-4 before); two: the second sees the first step's KL and lowers it once
    assert stats["ppo/lr"] == pytest.approx(1e-4 if minibatches == 1 else 1e-4 / 1.5, rel=1e-12)
