"""Domain randomisation: ranges hold, and the spread over 4096 environments is what the config says."""

import pytest
import torch

from ampkit.envs.curriculum import CurriculumConfig, ThresholdCurriculum
from ampkit.envs.randomization import (
    ActionDelay,
    DomainRandomizationConfig,
    Range,
    add_observation_noise,
    push_velocity,
    resample,
    sample_parameters,
)
from ampkit.errors import ConfigError

N = 4096
CFG = DomainRandomizationConfig(
    friction=Range(0.5, 1.25),
    mass_scale=Range(0.8, 1.2),
    pd_gain_scale=Range(0.9, 1.1),
    action_delay=(0, 3),
    push_interval_s=4.0,
    push_velocity=Range(0.2, 1.0),
    obs_noise_std=0.05,
)


def check_uniform(x: torch.Tensor, r: Range) -> None:
    assert x.min() >= r.low and x.max() <= r.high
    # Standard error of the mean of N uniform draws is std / sqrt(N); allow 5 of them.
    assert abs(x.double().mean().item() - r.mean) < 5 * r.std / x.numel() ** 0.5
    assert abs(x.double().std().item() - r.std) < 0.05 * r.std


def test_sampled_parameters_lie_in_their_ranges_with_the_right_spread():
    p = sample_parameters(CFG, N, num_bodies=15, generator=torch.Generator().manual_seed(0))
    check_uniform(p.friction, CFG.friction)
    check_uniform(p.mass_scale, CFG.mass_scale)
    assert p.mass_scale.shape == (N, 15)
    check_uniform(p.pd_gain_scale, CFG.pd_gain_scale)
    check_uniform(p.push_phase, Range(0.0, 4.0))
    counts = torch.bincount(p.action_delay, minlength=4).double() / N
    assert p.action_delay.min() >= 0 and p.action_delay.max() <= 3
    assert (counts - 0.25).abs().max() < 0.03


def test_pushes_have_uniform_direction_and_bounded_magnitude():
    v = push_velocity(CFG, N, generator=torch.Generator().manual_seed(1))
    mag = v[:, :2].norm(dim=-1)
    check_uniform(mag, CFG.push_velocity)
    assert v[:, 2].abs().max() == 0
    assert v[:, :2].mean(0).norm() < 0.03  # no preferred direction


def test_observation_noise_has_the_configured_std():
    obs = torch.zeros(N, 8)
    noisy = add_observation_noise(obs, 0.05, generator=torch.Generator().manual_seed(2))
    assert abs(noisy.std().item() - 0.05) < 0.002 and abs(noisy.mean().item()) < 0.002
    assert add_observation_noise(obs, 0.0) is obs


def test_resample_touches_only_the_reset_envs():
    g = torch.Generator().manual_seed(3)
    p = sample_parameters(CFG, 64, 15, generator=g)
    before = p.friction.clone(), p.mass_scale.clone()
    ids = torch.tensor([3, 10, 40])
    resample(p, CFG, ids, generator=g)
    keep = torch.ones(64, dtype=torch.bool)
    keep[ids] = False
    assert torch.equal(p.friction[keep], before[0][keep]) and torch.equal(p.mass_scale[keep], before[1][keep])
    assert not torch.equal(p.friction[ids], before[0][ids])


def test_disabled_quantities_are_none():
    p = sample_parameters(DomainRandomizationConfig(), 8, 15)
    assert p.friction is None and p.mass_scale is None and p.pd_gain_scale is None and p.push_phase is None
    assert torch.equal(p.action_delay, torch.zeros(8, dtype=torch.long))


def test_action_delay_by_hand():
    d = ActionDelay(num_envs=3, action_dim=1, max_delay=2)
    delay = torch.tensor([0, 1, 2])
    outs = [d.push(torch.full((3, 1), float(t)), delay)[:, 0].tolist() for t in (1, 2, 3, 4)]
    # env 0 gets the action at once; env 1 one step late; env 2 two steps late (zeros before).
    assert outs == [[1, 0, 0], [2, 1, 0], [3, 2, 1], [4, 3, 2]]
    d.reset(torch.tensor([2]))
    assert d.push(torch.full((3, 1), 5.0), delay)[:, 0].tolist() == [5, 4, 0]


def test_config_errors_name_the_field():
    with pytest.raises(ConfigError, match=r"Range\(2.0, 1.0\)"):
        Range(2.0, 1.0)
    with pytest.raises(ConfigError, match="action_delay"):
        DomainRandomizationConfig(action_delay=(2, 1))
    with pytest.raises(ConfigError, match="push_interval_s"):
        DomainRandomizationConfig(push_interval_s=0.0)


def test_curriculum_widens_the_range_when_the_metric_passes():
    cfg = CurriculumConfig(start=Range(0.5, 1.0), end=Range(0.0, 4.0), threshold=0.8, step=0.5, ema=0.0, patience=1)
    c = ThresholdCurriculum(cfg)
    assert c.update(0.5) is False and c.level == 0.0
    assert c.update(0.9) is True and c.level == 0.5
    assert (c.range.low, c.range.high) == (0.25, 2.5)
    assert c.update(0.9) is False  # patience
    assert c.update(0.9) is True and c.level == 1.0
    assert (c.range.low, c.range.high) == (0.0, 4.0)
    assert c.update(1.0) is False and c.level == 1.0  # saturates
    restored = ThresholdCurriculum(cfg)
    restored.load_state_dict(c.state_dict())
    assert restored.state_dict() == c.state_dict()


def test_curriculum_moving_average_and_lower_is_better():
    cfg = CurriculumConfig(Range(0, 1), Range(0, 2), threshold=0.1, ema=0.5, patience=0, higher_is_better=False)
    c = ThresholdCurriculum(cfg)
    c.update(0.3)  # average 0.3
    assert c.update(0.0) is False and c.average == pytest.approx(0.15)
    assert c.update(0.0) is True and c.average is None  # 0.075 passed; the next level starts a new average


def test_curriculum_judges_each_level_on_its_own_values_only():
    # one value of 300 at level 0 and then 100 at level 0.1, threshold 150: with the old average carried
    # over (0.9 a step) it read 100 + 200 * 0.9^6 = 206 after the 5-update wait and rose twice more
    cfg = CurriculumConfig(start=Range(0.1, 0.3), end=Range(0.0, 0.8), threshold=150.0)
    c = ThresholdCurriculum(cfg)
    assert c.update(300.0) is True and c.level == pytest.approx(0.1)
    rises = [c.update(100.0) for _ in range(12)]
    assert not any(rises) and c.level == pytest.approx(0.1) and c.average == pytest.approx(100.0)


def test_a_misspelt_episode_metric_is_refused():
    # absent episode statistics are taken for an iteration where no episode ended: a typo never advanced
    with pytest.raises(ConfigError, match=r"metric = 'episode/lenght': the episode statistics are"):
        CurriculumConfig(Range(0, 1), Range(0, 2), threshold=1.0, metric="episode/lenght")
    assert CurriculumConfig(Range(0, 1), Range(0, 2), threshold=1.0, metric="episode/task_return")


def test_ten_steps_of_a_tenth_reach_level_one_exactly():
    c = ThresholdCurriculum(CurriculumConfig(Range(0, 1), Range(0, 2), threshold=0.0, ema=0.0, patience=0))
    assert [c.update(1.0) for _ in range(11)] == [True] * 10 + [False]
    assert c.level == 1.0 and c.range.high == 2.0
