"""Task reward kernels against hand-computed values, goal resampling and heading-frame goals."""

import math

import pytest
import torch

from ampkit.envs.tasks import Task, TaskConfig, heading_reward, location_reward, to_heading_frame
from ampkit.errors import ConfigError


def test_heading_reward_hand_values():
    d = torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    v_star = torch.tensor([1.0, 2.0, 1.5])
    v = torch.tensor([[1.0, 5.0], [3.0, 1.0], [-0.5, 0.0]])
    # along d*: 1.0, 1.0, -0.5 -> errors 0, 1, 2 -> exp(0), exp(-0.25), exp(-1)
    r = heading_reward(d, v_star, v)
    torch.testing.assert_close(r, torch.tensor([1.0, math.exp(-0.25), math.exp(-1.0)]))
    # a sharper kernel (legged-robot trackers: exp(-e^2 / 0.25)): errors 0, 1, 2 -> exp(0), exp(-4), exp(-16)
    r = heading_reward(d, v_star, v, kernel=4.0)
    torch.testing.assert_close(r, torch.tensor([1.0, math.exp(-4.0), math.exp(-16.0)]))


def test_task_reward_uses_the_configured_kernel():
    # one env, target speed 0.8 m/s ahead, the body at rest: exp(-k 0.64)
    for k, want in ((0.25, math.exp(-0.16)), (4.0, math.exp(-2.56))):
        task = Task(TaskConfig(name="heading", speed_range=(0.8, 0.8), speed_kernel=k), 1, 0.1, torch.Generator())
        task.reset(torch.tensor([0]), torch.zeros(1, 2), torch.zeros(1))
        torch.testing.assert_close(task.reward(torch.zeros(1, 2), torch.zeros(1, 2)), torch.tensor([want]))
    with pytest.raises(ConfigError, match="task.speed_kernel=0.0: must be positive"):
        TaskConfig(name="heading", speed_kernel=0.0)


def test_relative_heading_error_hand_values():
    d = torch.tensor([[1.0, 0.0]] * 4)
    v_star = torch.tensor([0.3, 1.5, 0.5, 0.0])
    v = torch.tensor([[0.0, 0.0], [0.0, 0.0], [0.6, 0.0], [0.05, 0.0]])
    # errors / v*: 0.3/0.3 = 1, 1.5/1.5 = 1, -0.1/0.5 = -0.2, and at v* = 0 the floor 0.1: -0.05/0.1 = -0.5
    r = heading_reward(d, v_star, v, kernel=8.0, relative=True)
    want = [math.exp(-8.0), math.exp(-8.0), math.exp(-8.0 * 0.04), math.exp(-8.0 * 0.25)]
    torch.testing.assert_close(r, torch.tensor(want))
    # standing still at 0.3 m/s: exp(-8) relative against exp(-8 * 0.09) absolute
    task = Task(
        TaskConfig(name="heading", speed_range=(0.3, 0.3), speed_kernel=8.0, speed_error="relative"),
        1,
        0.1,
        torch.Generator(),
    )
    task.reset(torch.tensor([0]), torch.zeros(1, 2), torch.zeros(1))
    torch.testing.assert_close(task.reward(torch.zeros(1, 2), torch.zeros(1, 2)), torch.tensor([math.exp(-8.0)]))
    with pytest.raises(ConfigError, match="task.speed_error='percent': use one of"):
        TaskConfig(name="heading", speed_error="percent")


def test_location_reward_hand_values():
    target = torch.tensor([[3.0, 4.0], [1.0, 0.0], [0.0, 0.0]])
    root = torch.zeros(3, 2)
    v_star = torch.tensor([1.0, 1.0, 1.0])
    v = torch.tensor([[0.6, 0.8], [0.25, 0.0], [0.0, 0.0]])
    # row 0: |x*-x|^2 = 25, d* = (0.6, 0.8), d*.v = 1 -> shortfall 0
    # row 1: dist^2 = 1, d*.v = 0.25 -> shortfall 0.75
    # row 2: at the target: dist 0, d* = 0 -> shortfall 1
    want = torch.tensor([
        0.7 * math.exp(-12.5) + 0.3,
        0.7 * math.exp(-0.5) + 0.3 * math.exp(-0.5625),
        0.7 + 0.3 * math.exp(-1.0),
    ])  # fmt: skip
    torch.testing.assert_close(location_reward(target, root, v_star, v), want)
    # moving faster than v* towards the target is not penalised (max(0, .))
    fast = location_reward(target[:1], root[:1], v_star[:1], torch.tensor([[3.0, 4.0]]))
    torch.testing.assert_close(fast, torch.tensor([0.7 * math.exp(-12.5) + 0.3]))


def test_to_heading_frame_rotates_by_minus_heading():
    v = torch.tensor([[0.0, 1.0], [1.0, 0.0]])
    out = to_heading_frame(v, torch.tensor([math.pi / 2, math.pi / 2]))
    torch.testing.assert_close(out, torch.tensor([[1.0, 0.0], [0.0, -1.0]]), atol=1e-6, rtol=0)


def test_heading_task_goals_and_resampling():
    g = torch.Generator().manual_seed(0)
    task = Task(TaskConfig(name="heading", speed_range=(1.0, 2.0), change_seconds=1.0), 2000, 0.1, g)
    task.reset(torch.arange(2000), torch.zeros(2000, 2), torch.zeros(2000))
    torch.testing.assert_close(task.target_dir.norm(dim=-1), torch.ones(2000))
    assert 1.0 <= float(task.target_speed.min()) and float(task.target_speed.max()) <= 2.0
    before = task.target_dir.clone()
    task.update(torch.zeros(2000, 2), torch.zeros(2000))
    changed = (task.target_dir != before).any(dim=-1).float().mean()
    assert abs(float(changed) - 0.1) < 0.03  # dt / change_seconds per step
    obs = task.observation(torch.zeros(2000, 2), torch.zeros(2000))
    assert obs.shape == (2000, 3)
    torch.testing.assert_close(obs[:, :2], task.target_dir)


def test_location_task_replaces_reached_targets():
    g = torch.Generator().manual_seed(1)
    task = Task(TaskConfig(name="location", location_radius=(2.0, 3.0), reach_radius=0.5), 3, 0.1, g)
    task.reset(torch.arange(3), torch.zeros(3, 2), torch.zeros(3))
    d = task.target_pos.norm(dim=-1)
    assert bool(((d >= 2.0) & (d <= 3.0)).all())
    root = task.target_pos.clone()
    root[1:] = 0.0  # env 0 stands on its target
    old = task.target_pos.clone()
    task.update(root, torch.zeros(3))
    assert not torch.equal(task.target_pos[0], old[0]) and torch.equal(task.target_pos[1:], old[1:])
    assert task.observation(root, torch.zeros(3)).shape == (3, 2)


def test_speed_along_is_the_velocity_component_towards_the_goal():
    heading = Task(TaskConfig(name="heading"), 2, 0.1, torch.Generator())
    heading.target_dir.copy_(torch.tensor([[1.0, 0.0], [0.6, 0.8]]))
    v = torch.tensor([[2.0, 5.0], [1.0, 1.0]])
    torch.testing.assert_close(heading.speed_along(torch.zeros(2, 2), v), torch.tensor([2.0, 1.4]))
    location = Task(TaskConfig(name="location"), 2, 0.1, torch.Generator())
    location.target_pos.copy_(torch.tensor([[3.0, 4.0], [0.0, -2.0]]))
    root = torch.tensor([[0.0, 0.0], [0.0, 0.0]])  # directions (0.6, 0.8) and (0, -1)
    torch.testing.assert_close(location.speed_along(root, v), torch.tensor([0.6 * 2 + 0.8 * 5, -1.0]))
    assert torch.equal(Task(TaskConfig(), 2, 0.1, torch.Generator()).speed_along(root, v), torch.zeros(2))


def test_imitate_has_no_goal_and_zero_reward():
    task = Task(TaskConfig(), 4, 0.1, torch.Generator())
    assert TaskConfig().obs_dim == 0
    assert torch.equal(task.reward(torch.zeros(4, 2), torch.ones(4, 2)), torch.zeros(4))


def test_goal_angle_draws_goals_around_each_characters_facing():
    """Headings and location directions uniform in facing + [lo, hi]: checked against the facings by hand."""
    n = 4000
    facing = torch.linspace(-3.0, 3.0, n)  # radians, every direction
    for name in ("heading", "location"):
        task = Task(TaskConfig(name=name, goal_angle=(-0.5, 0.25), location_radius=(2.0, 2.0)), n, 0.1,
                    torch.Generator().manual_seed(3))  # fmt: skip
        task.reset(torch.arange(n), torch.zeros(n, 2), facing)
        vec = task.target_dir if name == "heading" else task.target_pos / 2.0
        torch.testing.assert_close(vec.norm(dim=-1), torch.ones(n))
        # the goal's angle from the facing, wrapped to (-pi, pi]
        rel = torch.atan2(vec[:, 1], vec[:, 0]) - facing
        rel = torch.atan2(torch.sin(rel), torch.cos(rel))
        assert float(rel.min()) >= -0.5 - 1e-5 and float(rel.max()) <= 0.25 + 1e-5
        assert abs(float(rel.mean()) - (-0.125)) < 0.01  # uniform on [-0.5, 0.25]: mean -0.125, std 0.2165
        assert abs(float(rel.std()) - 0.75 / math.sqrt(12)) < 0.01
    # seen from the character (heading frame), the goal lies ahead: x = cos(rel) >= cos(0.5)
    task = Task(TaskConfig(name="heading", goal_angle=(-0.5, 0.5)), n, 0.1, torch.Generator().manual_seed(4))
    task.reset(torch.arange(n), torch.zeros(n, 2), facing)
    assert float(task.observation(torch.zeros(n, 2), facing)[:, 0].min()) >= math.cos(0.5) - 1e-5
    # mid-episode changes (dt / change_seconds = 2% of goals a step) draw around the facing of that step
    before = task.target_dir.clone()
    task.update(torch.zeros(n, 2), facing + 1.0)
    changed = (task.target_dir != before).any(dim=-1)
    assert 40 <= int(changed.sum()) <= 130  # binomial(4000, 0.02): 80 +- 9
    ahead = task.observation(torch.zeros(n, 2), facing + 1.0)[:, 0] >= math.cos(0.5) - 1e-5
    assert torch.equal(ahead[changed], torch.ones(int(changed.sum()), dtype=torch.bool))
    assert float(ahead[~changed].float().mean()) < 0.1  # the others still point 1 rad away from the new facing


def test_goal_angle_none_keeps_the_world_frame_draw():
    """Without goal_angle a goal ignores the facing: the same seed gives the same headings for any facing."""
    a = Task(TaskConfig(name="heading"), 50, 0.1, torch.Generator().manual_seed(5))
    b = Task(TaskConfig(name="heading"), 50, 0.1, torch.Generator().manual_seed(5))
    a.reset(torch.arange(50), torch.zeros(50, 2), torch.zeros(50))
    b.reset(torch.arange(50), torch.zeros(50, 2), torch.full((50,), 2.0))
    assert torch.equal(a.target_dir, b.target_dir)


def test_start_goal_spread_zero_asks_for_the_start_speed_clipped_to_the_range():
    task = Task(TaskConfig(name="heading", speed_range=(1.0, 4.0), start_goal_spread=0.0), 3, 0.1,
                torch.Generator().manual_seed(0))  # fmt: skip
    facing = torch.tensor([0.0, math.pi / 2, -3.0])
    task.reset(torch.arange(3), torch.zeros(3, 2), facing, torch.tensor([0.5, 2.2, 5.0]))
    torch.testing.assert_close(task.target_speed, torch.tensor([1.0, 2.2, 4.0]))
    torch.testing.assert_close(task.target_dir, torch.tensor([[1.0, 0.0], [0.0, 1.0], [-0.989992, -0.141120]]))
    task.reset(torch.arange(3), torch.zeros(3, 2), facing)  # a later goal (no start speed): any direction
    assert float((task.target_dir - torch.stack((facing.cos(), facing.sin()), -1)).norm(dim=-1).min()) > 1e-3


def test_start_goal_spread_draws_the_first_goal_around_the_start_speed_and_later_ones_from_the_range():
    n = 4000
    cfg = TaskConfig(name="heading", speed_range=(1.0, 4.0), start_goal_spread=0.5, change_seconds=0.1)
    task = Task(cfg, n, 0.1, torch.Generator().manual_seed(1))
    start = torch.where(torch.arange(n) % 2 == 0, 3.6, 1.2)  # run starts, walk starts
    task.reset(torch.arange(n), torch.zeros(n, 2), torch.zeros(n), start)
    run, walk = task.target_speed[::2], task.target_speed[1::2]
    assert 3.1 <= float(run.min()) < 3.15 and 4.0 >= float(run.max()) > 3.95  # 3.6 +- 0.5, clipped at 4
    assert float(walk.min()) == 1.0 and 1.65 < float(walk.max()) <= 1.7  # 1.2 +- 0.5, clipped at 1
    assert abs(float((run == 4.0).float().mean()) - 0.1) < 0.03  # 3.6 + 0.5 u > 4 for u > 0.8: 10%
    assert abs(float((walk == 1.0).float().mean()) - 0.3) < 0.03  # 1.2 - 0.5 + u < 1 for u < 0.6: 30%
    task.update(torch.zeros(n, 2), torch.zeros(n))  # dt / change_seconds = 1: every goal redrawn
    assert abs(float(task.target_speed.mean()) - 2.5) < 0.05 and float(task.target_speed.min()) < 1.05
    assert abs(float(task.target_dir[:, 0].mean())) < 0.05  # no longer along the facing (0 rad)


def test_start_goal_spread_with_goal_angle_draws_the_first_direction_around_the_facing():
    cfg = TaskConfig(name="heading", start_goal_spread=0.0, goal_angle=(-0.5, 0.5))
    task = Task(cfg, 2000, 0.1, torch.Generator().manual_seed(2))
    facing = torch.full((2000,), 1.0)
    task.reset(torch.arange(2000), torch.zeros(2000, 2), facing, torch.ones(2000))
    angle = torch.atan2(task.target_dir[:, 1], task.target_dir[:, 0])
    assert 0.5 <= float(angle.min()) < 0.51 and 1.49 < float(angle.max()) <= 1.5


def test_start_speed_is_ignored_without_a_spread():
    a = Task(TaskConfig(name="heading"), 50, 0.1, torch.Generator().manual_seed(5))
    b = Task(TaskConfig(name="heading"), 50, 0.1, torch.Generator().manual_seed(5))
    a.reset(torch.arange(50), torch.zeros(50, 2), torch.zeros(50))
    b.reset(torch.arange(50), torch.zeros(50, 2), torch.zeros(50), torch.full((50,), 9.0))
    assert torch.equal(a.target_speed, b.target_speed) and torch.equal(a.target_dir, b.target_dir)


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"name": "dance"}, "task.name"),
        ({"speed_range": (2.0, 1.0)}, "speed_range"),
        ({"reach_radius": 0.0}, "reach"),
        ({"goal_angle": (0.5, -0.5)}, "goal_angle"),
        ({"goal_angle": (-4.0, 0.0)}, "goal_angle"),
        ({"start_goal_spread": -0.1}, "start_goal_spread"),
    ],
)
def test_task_config_validation(kw, field):
    with pytest.raises(ConfigError, match=field):
        TaskConfig(**kw)


def test_per_environment_angle_bounds_draw_around_the_facing_where_set_and_over_the_circle_where_nan():
    """A multi-style env's per-style goal angles: rows with bounds draw facing + U[lo, hi]; nan rows draw
    2 pi u from the same random numbers as a task without bounds (same seed, same headings)."""
    n = 4000
    facing = torch.linspace(-3.0, 3.0, n)
    ranged = torch.arange(n) % 2 == 0
    bounds = torch.where(ranged[:, None], torch.tensor([-0.3, 0.6]), torch.tensor([math.nan, math.nan]))
    task = Task(TaskConfig(name="heading"), n, 0.1, torch.Generator().manual_seed(7))
    plain = Task(TaskConfig(name="heading"), n, 0.1, torch.Generator().manual_seed(7))
    task.set_angle_bounds(torch.arange(n), bounds)
    task.reset(torch.arange(n), torch.zeros(n, 2), facing)
    plain.reset(torch.arange(n), torch.zeros(n, 2), facing)
    assert torch.equal(task.target_dir[~ranged], plain.target_dir[~ranged])
    rel = torch.atan2(task.target_dir[ranged, 1], task.target_dir[ranged, 0]) - facing[ranged]
    rel = torch.atan2(torch.sin(rel), torch.cos(rel))
    assert -0.3 - 1e-5 <= float(rel.min()) < -0.29 and 0.59 < float(rel.max()) <= 0.6 + 1e-5
    assert abs(float(rel.mean()) - 0.15) < 0.015  # uniform on [-0.3, 0.6]: mean 0.15, sd 0.26
    assert abs(float(rel.std()) - 0.9 / math.sqrt(12)) < 0.01
    # an episode's first goal under start_goal_spread: straight ahead on nan rows, facing + U[lo, hi] on the others
    first = Task(TaskConfig(name="heading", start_goal_spread=0.0), n, 0.1, torch.Generator().manual_seed(8))
    first.set_angle_bounds(torch.arange(n), bounds)
    first.reset(torch.arange(n), torch.zeros(n, 2), facing, torch.ones(n))
    ahead = torch.stack((facing.cos(), facing.sin()), -1)
    torch.testing.assert_close(first.target_dir[~ranged], ahead[~ranged])
    off = torch.atan2(first.target_dir[ranged, 1], first.target_dir[ranged, 0]) - facing[ranged]
    off = torch.atan2(torch.sin(off), torch.cos(off))
    assert float(off.min()) >= -0.3 - 1e-5 and float(off.max()) <= 0.6 + 1e-5 and float(off.std()) > 0.2
    # the bounds are part of the goal state (exact resume), finite (a checkpoint refuses nan and inf)
    from ampkit.train.health import require_finite_state

    require_finite_state(task.state_dict(), "checkpoint.pt")
    again = Task(TaskConfig(name="heading"), n, 0.1, torch.Generator().manual_seed(9))
    again.load_state_dict(task.state_dict())
    assert torch.equal(again.angle_ranged, ranged)
    task.gen.manual_seed(9)
    for t in (task, again):
        t.reset(torch.arange(n), torch.zeros(n, 2), facing)
    assert torch.equal(again.target_dir, task.target_dir)
