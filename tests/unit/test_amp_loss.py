import math

import pytest
import torch
from torch import nn

from ampkit.errors import ConfigError
from ampkit.structured.loss import AMPLoss, AMPLossConfig
from ampkit.structured.priors import sequence_features


class FirstFrameX(nn.Module):
    """Logit of joint j = its first feature (x position) at frame 0: [B, T, J, D] -> [B, J]."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x[:, 0, :, 0]


class Linear(nn.Module):
    """One logit, linear in the flattened features."""

    def __init__(self, n: int) -> None:
        super().__init__()
        self.w = nn.Parameter(torch.arange(1.0, n + 1.0) / n)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x.reshape(len(x), -1) @ self.w)[:, None]


def _seq(logits: list[list[float]]) -> torch.Tensor:
    """Sequences [B, 3, J, 3] whose first-frame x position of joint j is logits[b][j]."""
    v = torch.tensor(logits)
    s = torch.zeros(v.shape[0], 3, v.shape[1], 3)
    s[:, 0, :, 0] = v
    return s


def test_lsgan_discriminator_loss_per_joint_weights_hand_value():
    amp = AMPLoss(FirstFrameX(), 2, AMPLossConfig(loss="lsgan", parent_context=False), joint_weights=[1.0, 3.0])
    real = _seq([[1.0, 2.0], [0.0, 2.0]])
    fake = _seq([[-1.0, 0.0], [1.0, 0.0]])
    # joint 0: mean((1-1)^2, (0-1)^2) + mean((-1+1)^2, (1+1)^2) = 0.5 + 2 = 2.5
    # joint 1: mean(1, 1) + mean(1, 1) = 2;  weights 1/4, 3/4 -> 0.625 + 1.5 = 2.125
    assert float(amp.discriminator_loss(real, fake)) == pytest.approx(2.125)
    # generator, real target 1: joint 0 mean(4, 0) = 2, joint 1 mean(1, 1) = 1 -> 0.5 + 0.75
    assert float(amp.generator_loss(fake)) == pytest.approx(1.25)


def test_bce_losses_hand_value_equal_weights():
    amp = AMPLoss(FirstFrameX(), 2, AMPLossConfig(loss="bce", parent_context=False))
    real = _seq([[0.0, 2.0]])
    fake = _seq([[1.0, -1.0]])
    sp = lambda x: math.log1p(math.exp(x))  # noqa: E731
    d = 0.5 * (sp(-0.0) + sp(1.0)) + 0.5 * (sp(-2.0) + sp(-1.0))
    assert float(amp.discriminator_loss(real, fake)) == pytest.approx(d)
    assert float(amp.generator_loss(fake)) == pytest.approx(0.5 * (sp(-1.0) + sp(1.0)))


def test_gradient_penalty_is_taken_on_normalised_features():
    j, t = 2, 3
    prior = Linear(t * j * 9)
    amp = AMPLoss(prior, j, AMPLossConfig(gp_weight=2.0, parent_context=False))
    real = torch.randn(5, t, j, 3)
    fake = torch.randn(5, t, j, 3)
    amp.fit_normaliser(torch.randn(50, t, j, 3) * 4.0)  # std far from 1
    no_gp = AMPLoss(prior, j, AMPLossConfig(gp_weight=0.0, parent_context=False))
    no_gp.load_state_dict(amp.state_dict())
    # Linear logit: d logit / d normalised features = w, whatever the normaliser -> GP = ||w||^2.
    expected = 2.0 * float(prior.w.detach().square().sum())
    got = float((amp.discriminator_loss(real, fake) - no_gp.discriminator_loss(real, fake)).detach())
    assert got == pytest.approx(expected, rel=1e-5)
    # Lazy regularisation: the scale multiplies the penalty, 0 skips it.
    got4 = float((amp.discriminator_loss(real, fake, 4.0) - no_gp.discriminator_loss(real, fake)).detach())
    assert got4 == pytest.approx(4 * expected, rel=1e-5)
    assert float(amp.discriminator_loss(real, fake, 0.0).detach()) == pytest.approx(
        float(no_gp.discriminator_loss(real, fake).detach())
    )


def test_per_joint_penalties_are_weighted_as_their_losses():
    # FirstFrameX: logit k is joint k's first normalised feature at frame 0, gradient the unit vector there:
    # GP_k = 1 for each joint, so sum_k w_k GP_k = 1 for any weights (the gradient of sum_k w_k d_k: 1/16 + 9/16)
    j = 2
    for weights in ([1.0, 3.0], None):
        amp = AMPLoss(FirstFrameX(), j, AMPLossConfig(gp_weight=2.0, parent_context=False), joint_weights=weights)
        no_gp = AMPLoss(FirstFrameX(), j, AMPLossConfig(gp_weight=0.0, parent_context=False), joint_weights=weights)
        real, fake = _seq([[1.0, 2.0], [0.0, 2.0]]), _seq([[-1.0, 0.0], [1.0, 0.0]])
        got = float((amp.discriminator_loss(real, fake) - no_gp.discriminator_loss(real, fake)).detach())
        assert got == pytest.approx(2.0 * 1.0, rel=1e-6)


def test_one_explicit_weight_for_two_logits_is_refused_and_one_frame_cannot_be_normalised():
    amp = AMPLoss(FirstFrameX(), 2, AMPLossConfig(parent_context=False), joint_weights=[5.0])
    with pytest.raises(ConfigError, match="1 entries but the prior gives 2 logits"):
        amp.generator_loss(_seq([[1.0, 2.0]]))
    with pytest.raises(ConfigError, match="at least 2"):
        amp.fit_normaliser(torch.randn(1, 1, 2, 3))


def test_normaliser_and_features():
    parents = (-1, 0)
    amp = AMPLoss(FirstFrameX(), 2, AMPLossConfig(), parents=parents)
    data = torch.randn(200, 4, 2, 3) * 3 + 1
    amp.fit_normaliser(data)
    f = amp.features(data).reshape(-1, 2, 12)
    torch.testing.assert_close(f.mean(0), torch.zeros(2, 12), atol=1e-5, rtol=0)
    raw = sequence_features(data, parents).reshape(-1, 2, 12)
    torch.testing.assert_close(amp.feat_std, raw.std(0).clamp_min(1e-3))


def test_discriminator_loss_does_not_reach_the_generator_and_generator_loss_does():
    amp = AMPLoss(Linear(3 * 2 * 9), 2, AMPLossConfig(parent_context=False))
    fake = torch.randn(4, 3, 2, 3, requires_grad=True)
    amp.discriminator_loss(torch.randn(4, 3, 2, 3), fake).backward()
    assert fake.grad is None
    amp.generator_loss(fake).backward()
    assert fake.grad is not None and fake.grad.abs().sum() > 0


def test_feature_loss_hand_value():
    amp = AMPLoss(FirstFrameX(), 2, AMPLossConfig(feature_weight=0.5, parent_context=False))
    f = torch.tensor([[1.0, 2.0], [3.0, 4.0]], requires_grad=True)
    ref = torch.tensor([[1.0, 0.0], [0.0, 4.0]], requires_grad=True)
    loss = amp.feature_loss(f, ref)
    assert float(loss.detach()) == pytest.approx(0.5 * (0 + 4 + 9 + 0) / 4)
    loss.backward()
    assert ref.grad is None
    torch.testing.assert_close(f.grad, 0.5 * 2 * (f - ref).detach() / 4)


def test_config_errors_name_the_field():
    with pytest.raises(ConfigError, match="loss"):
        AMPLossConfig(loss="wgan")
    with pytest.raises(ConfigError, match="gp_weight"):
        AMPLossConfig(gp_weight=-1.0)
    with pytest.raises(ConfigError, match="parents"):
        AMPLoss(FirstFrameX(), 2, AMPLossConfig(parent_context=True))
    amp = AMPLoss(FirstFrameX(), 2, AMPLossConfig(parent_context=False), joint_weights=[1.0, 1.0, 1.0])
    with pytest.raises(ConfigError, match="joint_weights"):
        amp.generator_loss(_seq([[0.0, 0.0]]))
