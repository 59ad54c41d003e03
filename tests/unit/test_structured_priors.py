import torch
from torch import nn

from ampkit.eval.pose_metrics import accel_error
from ampkit.structured.loss import AMPLoss, AMPLossConfig
from ampkit.structured.priors import HolisticGRUPrior, LoopedPerJointPrior, PerJointGRUPrior, sequence_features


def _pair(j: int, d: int, h: int, seed: int = 0) -> tuple[LoopedPerJointPrior, PerJointGRUPrior]:
    torch.manual_seed(seed)
    loop = LoopedPerJointPrior(j, d, h).double()
    batched = PerJointGRUPrior(j, d, h).double()
    batched.load_from_modules(loop.grus, loop.heads)
    return loop, batched


def test_batched_per_joint_prior_equals_loop_of_nn_gru_forward_and_gradients():
    j, d, h = 6, 12, 16
    loop, batched = _pair(j, d, h)
    x = torch.randn(9, 7, j, d, dtype=torch.float64)
    xl = x.clone().requires_grad_()
    xb = x.clone().requires_grad_()
    out_l, out_b = loop(xl), batched(xb)
    assert out_b.shape == (9, j)
    torch.testing.assert_close(out_b, out_l, rtol=0, atol=1e-12)
    w = torch.randn(9, j, dtype=torch.float64)
    (out_l * w).sum().backward()
    (out_b * w).sum().backward()
    torch.testing.assert_close(xb.grad, xl.grad, rtol=0, atol=1e-12)
    for k, (g, lin) in enumerate(zip(loop.grus, loop.heads, strict=True)):
        torch.testing.assert_close(batched.weight_ih.grad[k], g.weight_ih_l0.grad, rtol=0, atol=1e-11)
        torch.testing.assert_close(batched.weight_hh.grad[k], g.weight_hh_l0.grad, rtol=0, atol=1e-11)
        torch.testing.assert_close(batched.bias_ih.grad[k], g.bias_ih_l0.grad, rtol=0, atol=1e-11)
        torch.testing.assert_close(batched.bias_hh.grad[k], g.bias_hh_l0.grad, rtol=0, atol=1e-11)
        torch.testing.assert_close(batched.head_weight.grad[k], lin.weight.grad[0], rtol=0, atol=1e-11)
        torch.testing.assert_close(batched.head_bias.grad[k], lin.bias.grad[0], rtol=0, atol=1e-11)


def test_per_joint_priors_are_independent():
    # Changing joint 2's input changes only joint 2's logit.
    _, batched = _pair(4, 9, 8)
    x = torch.randn(3, 5, 4, 9, dtype=torch.float64)
    y = x.clone()
    y[:, :, 2] += 1.0
    diff = (batched(y) - batched(x)).abs()
    assert diff[:, 2].min() > 0
    assert diff[:, [0, 1, 3]].max() == 0


def test_holistic_prior_matches_manual_gru_and_shape():
    torch.manual_seed(1)
    prior = HolisticGRUPrior(3, 4, hidden=5).double()
    x = torch.randn(2, 6, 3, 4, dtype=torch.float64)
    out, _ = prior.gru(x.reshape(2, 6, 12))
    torch.testing.assert_close(prior(x), prior.head(out.mean(1)))
    # One GRU step by hand (h0 = 0): h1 = (1 - z) * n with n = tanh(W_in x + b_in + r * b_hn).
    g = prior.gru
    xi = x[:, 0].reshape(2, 12)
    gi = xi @ g.weight_ih_l0.T + g.bias_ih_l0
    r = torch.sigmoid(gi[:, :5] + g.bias_hh_l0[:5])
    z = torch.sigmoid(gi[:, 5:10] + g.bias_hh_l0[5:10])
    n = torch.tanh(gi[:, 10:] + r * g.bias_hh_l0[10:])
    torch.testing.assert_close(out[:, 0], (1 - z) * n)


def test_sequence_features_hand_values():
    pos = torch.zeros(1, 3, 2, 3)
    pos[0, :, 0, 0] = torch.tensor([0.0, 1.0, 3.0])  # joint 0 x: velocity (0, 1, 2), accel (0, 0, 3 - 2 + 0)
    pos[0, :, 1, 0] = 5.0  # joint 1 at rest at x = 5, child of joint 0
    f = sequence_features(pos, parents=(-1, 0))
    assert f.shape == (1, 3, 2, 12)
    torch.testing.assert_close(f[0, :, 0, 3], torch.tensor([0.0, 1.0, 2.0]))
    torch.testing.assert_close(f[0, :, 0, 6], torch.tensor([0.0, 0.0, 1.0]))
    torch.testing.assert_close(f[0, :, 0, 9], torch.tensor([0.0, 1.0, 3.0]))  # parent -1: offset from origin
    torch.testing.assert_close(f[0, :, 1, 9], torch.tensor([5.0, 4.0, 2.0]))  # 5 - joint 0's x
    assert sequence_features(pos).shape == (1, 3, 2, 9)
    steady = torch.arange(4.0)[None, :, None, None].expand(1, 4, 1, 3)  # constant velocity 1: no acceleration
    torch.testing.assert_close(sequence_features(steady)[0, :, 0, 6:9], torch.zeros(4, 3))


def _smooth_motion(n: int, t: int, j: int, g: torch.Generator) -> torch.Tensor:
    """Random sinusoidal joint trajectories [n, t, j, 3] (smooth, like real motion)."""
    time = torch.arange(t, dtype=torch.float32)[None, :, None, None]
    freq = 0.1 + 0.2 * torch.rand(n, 1, j, 3, generator=g)
    phase = 6.28 * torch.rand(n, 1, j, 3, generator=g)
    amp = 0.2 + 0.2 * torch.rand(n, 1, j, 3, generator=g)
    return amp * torch.sin(freq * time + phase)


class TemporalFilter(nn.Module):
    """A learnable 5-tap filter over time shared by all channels, initialised to the identity."""

    def __init__(self) -> None:
        super().__init__()
        self.k = nn.Parameter(torch.tensor([0.0, 0.0, 1.0, 0.0, 0.0]))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        xp = torch.cat((x[:, :1], x[:, :1], x, x[:, -1:], x[:, -1:]), dim=1)  # replicate-pad time
        return sum(self.k[i] * xp[:, i : i + x.shape[1]] for i in range(5))


def _accel(x: torch.Tensor) -> float:
    """Mean acceleration magnitude of [N, T, J, 3] sequences (accel error against a resting sequence)."""
    return float(accel_error(x, torch.zeros_like(x)))


def test_learning_generator_against_per_joint_prior_moves_acceleration_toward_real():
    """A generator that starts jittery learns, from the per-joint prior alone, to move like the data.

    The generator filters noisy copies of unseen smooth motions; nothing but the prior tells it that
    real motion is smooth.
    """
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    n, t, j = 64, 12, 4
    real_pool = _smooth_motion(4096, t, j, g)
    noisy_pool = _smooth_motion(4096, t, j, g) + 0.03 * torch.randn(4096, t, j, 3, generator=g)
    gen = TemporalFilter()
    amp = AMPLoss(PerJointGRUPrior(j, 12, 16), j, AMPLossConfig(gp_weight=1.0), parents=(-1, 0, 1, 2))
    amp.fit_normaliser(real_pool)
    real_acc = _accel(real_pool)
    with torch.no_grad():
        start_acc = _accel(gen(noisy_pool))
    opt_g = torch.optim.Adam(gen.parameters(), lr=0.01)
    opt_d = torch.optim.Adam(amp.parameters(), lr=3e-3)
    for step in range(150):
        fake = gen(noisy_pool[torch.randint(0, len(noisy_pool), (n,), generator=g)])
        real = real_pool[torch.randint(0, len(real_pool), (n,), generator=g)]
        d = amp.discriminator_loss(real, fake, penalty_scale=4.0 if step % 4 == 0 else 0.0)
        opt_d.zero_grad()
        d.backward()
        opt_d.step()
        loss = amp.generator_loss(fake)
        opt_g.zero_grad()
        loss.backward()
        opt_g.step()
    with torch.no_grad():
        end_acc = _accel(gen(noisy_pool))
    # The noisy start has several times the data's acceleration; training closes most of the gap.
    assert start_acc > 3 * real_acc
    assert abs(end_acc - real_acc) < 0.5 * abs(start_acc - real_acc), (start_acc, end_acc, real_acc, gen.k)
