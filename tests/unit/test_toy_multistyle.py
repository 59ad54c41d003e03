"""toy-multistyle: style commands in the observation, per-style references, history refilled per style."""

import torch

from ampkit.envs.toy_multistyle import ToyMultiStyleConfig, ToyMultiStyleEnv, ToyStyleSpec


def lateral(windows: torch.Tensor) -> torch.Tensor:
    """Mean |sideways component| of the velocity-in-previous-heading features of [n, 2K] windows."""
    return windows.reshape(windows.shape[0], -1, 2)[..., 1].abs().mean(-1)


def test_references_differ_by_style():
    env = ToyMultiStyleEnv(4, seed=0)
    ref = env.sample_reference_amp_obs_styles(2000)
    # zig-zag at 1 m/s swinging +-45 deg: sideways part ~ sin(90 deg) = 1 (alternate swings);
    # straight glide: ~0 (only the slow heading drift).
    assert lateral(ref[0]).mean() > 0.8 and lateral(ref[1]).mean() < 0.1
    fwd1 = ref[1].reshape(-1, 2, 2)[..., 0]
    assert abs(fwd1.mean().item() - 1.5) < 0.05


def test_observation_ends_with_the_one_hot_command_and_extras_carry_style_ids():
    env = ToyMultiStyleEnv(64, seed=1)
    obs = env.reset()
    assert obs.shape == (64, env.obs_dim) and env.obs_dim == 5 + 2
    assert torch.equal(obs[:, 5:].argmax(-1), env.command.ids)
    ids_before = env.command.ids.clone()
    _, _, dones, extras = env.step(torch.zeros(64, 2))
    assert torch.equal(extras["style_ids"], ids_before)


def test_reset_refills_history_from_the_commanded_style():
    env = ToyMultiStyleEnv(512, seed=2)
    env.reset()
    w = env.history.window()
    lat = lateral(w)
    s = env.command.ids
    assert (s == 0).any() and (s == 1).any()
    assert lat[s == 0].min() > 0.4 and lat[s == 1].max() < 0.3


def test_switching_mid_episode_changes_the_command_at_the_configured_rate():
    env = ToyMultiStyleEnv(2048, seed=3, cfg=ToyMultiStyleConfig(switch_prob=0.1))
    env.reset()
    before = env.command.ids.clone()
    env.step(torch.zeros(2048, 2))
    changed = (env.command.ids != before).double().mean().item()
    # redrawn with p = 0.1, and a redraw lands on the other of 2 styles half the time (plus resets)
    assert 0.03 < changed < 0.08


def test_terminal_observation_carries_a_switch_where_the_episode_goes_on():
    env = ToyMultiStyleEnv(64, seed=3, cfg=ToyMultiStyleConfig(switch_prob=1.0))
    env.reset()
    switched = 0
    for _ in range(5):
        before = env.command.ids.clone()
        obs, _, dones, extras = env.step(torch.zeros(64, 2))
        live = ~dones
        switched += int((env.command.ids != before)[live].sum())
        assert torch.equal(extras["terminal_obs"][live], obs[live])
    assert switched > 100  # redrawn every step, to the other of 2 styles half the time: about 160 of 320


def test_data_free_style_is_reported():
    cfg = ToyMultiStyleConfig(styles=(ToyStyleSpec(1.0, 0.7), ToyStyleSpec(1.0, 0.0, has_data=False)))
    env = ToyMultiStyleEnv(8, seed=0, cfg=cfg)
    assert env.has_data == (True, False)
    assert set(env.sample_reference_amp_obs_styles(4)) == {0}
