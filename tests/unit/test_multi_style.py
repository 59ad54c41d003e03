"""Multi-AMP: the commanded style's discriminator alone gives the reward; data-free styles get none."""

import math

import pytest
import torch

from ampkit.adversarial.config import AMPConfig
from ampkit.adversarial.prior import StylePrior, per_style_means
from ampkit.envs.style_command import StyleCommand


def prior_of(input_dim, has_data, **amp):
    return StylePrior(input_dim, AMPConfig(**amp), has_data)


def constant_logit(prior: StylePrior, style: int, value: float) -> None:
    d = prior.disc(style)
    with torch.no_grad():
        for p in d.parameters():
            p.zero_()
        d.logit.bias.fill_(value)


def test_reward_comes_from_the_commanded_style_only():
    prior = prior_of(4, [True, True, False], hidden=(8,), reward_kind="lsgan", reward_scale=2.0)
    constant_logit(prior, 0, 1.0)  # lsgan reward max(0, 1 - 0.25 (1 - 1)^2) = 1 -> scale 2 -> 2
    constant_logit(prior, 1, -1.0)  # 1 - 0.25 * 4 = 0
    obs = torch.randn(6, 4)
    ids = torch.tensor([0, 1, 2, 0, 1, 2])
    r = prior.reward(obs, ids)
    assert torch.allclose(r, torch.tensor([2.0, 0.0, 0.0, 2.0, 0.0, 0.0]))
    # gail kind, one style: -log(1 - sigmoid(1)) = log(1 + e)
    gail = prior_of(4, [True, True, False], hidden=(8,), reward_kind="gail", reward_scale=1.0)
    gail.discs.load_state_dict(prior.discs.state_dict())
    r_gail = gail.reward(obs[:1], ids[:1])
    assert r_gail.tolist() == pytest.approx([math.log1p(math.e)], rel=1e-6)  # 1.31326


def test_data_free_style_has_no_discriminator_and_zero_reward():
    prior = prior_of(3, [False, True], hidden=(8,))
    assert prior.disc(0) is None and prior.disc(1) is not None and prior.num_styles == 2
    r = prior.reward(torch.randn(5, 3), torch.zeros(5, dtype=torch.long))
    assert torch.equal(r, torch.zeros(5))


def test_update_trains_each_style_on_its_own_data_with_its_own_optimiser():
    torch.manual_seed(0)
    amp = dict(hidden=(32,), learning_rate=3e-3, loss="bce", grad_penalty=0.0, logit_reg=0.0, weight_decay=0.0)
    prior = prior_of(2, [True, True], **amp)
    params0 = {id(p) for p in prior.disc(0).parameters()}
    params1 = {id(p) for p in prior.disc(1).parameters()}
    assert params0.isdisjoint(params1)
    opt_params = [{id(p) for g in o.param_groups for p in g["params"]} for o in prior.optimizers.values()]
    assert opt_params == [params0, params1]
    # Style 0's reference sits at +2, style 1's at -2; the policy is at 0 under both commands.
    real = {0: torch.randn(256, 2) * 0.3 + 2.0, 1: torch.randn(256, 2) * 0.3 - 2.0}
    fake = torch.randn(512, 2) * 0.3
    ids = torch.arange(512) % 2
    for _ in range(150):
        stats = prior.update(lambda n: {s: r[:n] for s, r in real.items()}, fake, ids, steps=1, batch_size=256)
    assert {"disc/style0/acc_real", "disc/style1/acc_fake"} <= set(stats)
    assert len(prior.replays["0"]) == len(prior.replays["1"]) == 150 * 256  # each style's own windows
    with torch.no_grad():
        # Each discriminator accepts its own style's data and rejects the other style's.
        assert prior.disc(0)(real[0]).mean() > 0 > prior.disc(0)(real[1]).mean()
        assert prior.disc(1)(real[1]).mean() > 0 > prior.disc(1)(real[0]).mean()


def test_update_skips_a_style_with_no_fresh_samples():
    prior = prior_of(2, [True, True], hidden=(4,))
    before = [p.clone() for p in prior.disc(1).parameters()]
    real = {0: torch.randn(8, 2), 1: torch.randn(8, 2)}
    stats = prior.update(lambda n: real, torch.randn(8, 2), torch.zeros(8, dtype=torch.long), steps=2, batch_size=8)
    assert stats and all(k.startswith("disc/style0/") for k in stats)
    assert len(prior.replays["1"]) == 0 and len(prior.replays["0"]) == 8
    assert all(torch.equal(a, b) for a, b in zip(before, prior.disc(1).parameters(), strict=True))


def test_style_command_one_hot_and_switching_rate():
    g = torch.Generator().manual_seed(0)
    cmd = StyleCommand(num_envs=4096, num_styles=3, switch_prob=0.05, generator=g)
    oh = cmd.one_hot()
    assert oh.shape == (4096, 3) and torch.equal(oh.argmax(-1), cmd.ids) and torch.equal(oh.sum(-1), torch.ones(4096))
    counts = torch.bincount(cmd.ids, minlength=3).double() / 4096
    assert (counts - 1 / 3).abs().max() < 0.03
    redrawn = torch.stack([cmd.step() for _ in range(50)]).double().mean().item()
    assert abs(redrawn - 0.05) < 0.005
    fixed = StyleCommand(num_envs=16, num_styles=2, switch_prob=0.0, generator=g)
    ids = fixed.ids.clone()
    assert not fixed.step().any() and torch.equal(fixed.ids, ids)


def test_style_command_force_holds_resets_and_switches():
    import pytest

    from ampkit.errors import ConfigError

    cmd = StyleCommand(64, 3, switch_prob=1.0, generator=torch.Generator().manual_seed(0))
    cmd.force(2)
    assert (cmd.ids == 2).all()
    assert not cmd.step().any() and (cmd.ids == 2).all()  # no switches while forced
    cmd.reset(torch.arange(10))
    assert (cmd.ids == 2).all()
    cmd.force(None)
    switched = cmd.step()
    assert switched.all() and 0 < int((cmd.ids == 2).sum()) < 64  # free again: redrawn over all styles
    with pytest.raises(ConfigError, match="out of range"):
        cmd.force(3)


@pytest.mark.parametrize("num_styles", [1, 3])
def test_every_style_mixes_round_b_f_replayed_windows_into_b_negatives(monkeypatch, num_styles):
    """One rule for one style and many: B negatives, round(B * f) of them replayed once the buffer holds any."""
    import ampkit.adversarial.prior as prior_mod

    seen: list[torch.Tensor] = []
    real_objective = prior_mod.discriminator_objective

    def spy(disc, real, fake, *a, **k):
        seen.append(fake.detach().clone())
        return real_objective(disc, real, fake, *a, **k)

    monkeypatch.setattr(prior_mod, "discriminator_objective", spy)
    prior = prior_of(1, [True] * num_styles, hidden=(4,), replay_fraction=0.3)
    ids = torch.arange(30) % num_styles
    real = lambda n: {s: torch.zeros(n, 1) for s in range(num_styles)}  # noqa: E731
    prior.update(real, torch.full((30, 1), -1.0), ids, steps=1, batch_size=10)  # replay empty: all fresh
    assert [f.shape[0] for f in seen] == [10] * num_styles and all((f == -1).all() for f in seen)
    seen.clear()
    prior.update(real, torch.full((30, 1), 5.0), ids, steps=2, batch_size=10)  # replay holds the -1 windows
    for f in seen:  # round(10 * 0.3) = 3 replayed (-1) after 7 fresh (5)
        assert f.shape[0] == 10 and (f[:7] == 5).all() and (f[7:] == -1).all()
    assert len(seen) == 2 * num_styles
    assert all(len(b) == 60 // num_styles for b in prior.replays.values())


def test_statistics_are_means_over_the_steps_taken_when_some_are_skipped(monkeypatch):
    """A step with a NaN loss is skipped and counted; the logged means are over the other steps only."""
    import ampkit.adversarial.prior as prior_mod

    returned: list[dict[str, float]] = []
    real_objective = prior_mod.discriminator_objective

    def every_other_nan(disc, real, fake, *a, **k):
        loss, stats = real_objective(disc, real, fake, *a, **k)
        if len(returned) % 2:
            returned.append({})
            return loss * float("nan"), stats
        returned.append(stats)
        return loss, stats

    monkeypatch.setattr(prior_mod, "discriminator_objective", every_other_nan)
    prior = prior_of(2, [True], hidden=(4,))
    g = torch.Generator().manual_seed(0)
    out = prior.update(lambda n: {0: torch.randn(n, 2, generator=g) + 2}, torch.randn(40, 2, generator=g),
                       torch.zeros(40, dtype=torch.long), steps=4, batch_size=8, generator=g)  # fmt: skip
    taken = [s for s in returned if s]
    assert out["disc/skipped_steps"] == 2.0 and len(taken) == 2
    for k in taken[0]:
        assert out[k] == pytest.approx((taken[0][k] + taken[1][k]) / 2, rel=1e-12), k


def test_per_style_means_by_hand_and_a_style_without_windows_left_out():
    values = torch.tensor([1.0, 2.0, 4.0, 8.0, 0.5])
    ids = torch.tensor([0, 2, 0, 2, 0])
    out = per_style_means(values, ids, 3, "reward/style")
    assert out == {"reward/style0": pytest.approx(5.5 / 3), "reward/style2": 5.0}  # style 1 had no window
