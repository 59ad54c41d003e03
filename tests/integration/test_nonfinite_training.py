"""NaN and inf in training (issue 18): injected through a test hook, and from physics pushed to blow up.

Each is detected where it appears: broken environments are reset and counted, steps with a
non-finite loss are skipped, non-finite weights stop the run with a clear error, and a
non-finite checkpoint is never written.
"""

import pytest
import torch

from ampkit import cli
from ampkit.envs.toy_style import ToyStyleConfig, ToyStyleEnv
from ampkit.errors import NonFiniteError
from ampkit.train.checkpoint import CHECKPOINT_NAME, load_checkpoint
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer

NAN, INF = float("nan"), float("inf")


class _Injector:
    """A real toy environment whose step outputs get NaN/inf at chosen ``(step, env, field)``: the test hook."""

    def __init__(self, env, faults):
        self.env, self.faults, self.t = env, faults, 0
        self.resets: list[tuple[int, list[int], torch.Tensor]] = []
        for k in ("num_envs", "obs_dim", "action_dim", "amp_obs_dim", "max_episode_length", "dt"):
            setattr(self, k, getattr(env, k))

    def reset(self):
        return self.env.reset()

    def sample_reference_amp_obs(self, n, generator=None):
        return self.env.sample_reference_amp_obs(n, generator)

    def reset_envs(self, ids):
        obs = self.env.reset_envs(ids)
        self.resets.append((self.t, ids.tolist(), obs.clone()))
        return obs

    def step(self, actions):
        obs, r, dones, extras = self.env.step(actions)
        for step, i, field, value in self.faults:
            if step == self.t:
                if field == "obs":
                    obs[i, 0] = value
                elif field == "reward":
                    r[i] = value
                else:
                    extras[field][i, -1] = value
        self.t += 1
        return obs, r, dones, extras


def test_injected_nan_and_inf_reset_exactly_the_broken_envs_and_nothing_nonfinite_is_stored():
    faults = [(5, 3, "obs", NAN), (9, 7, "reward", INF), (12, 1, "amp_obs", -INF), (12, 2, "terminal_obs", NAN)]
    env = _Injector(ToyStyleEnv(16, seed=0, cfg=ToyStyleConfig()), faults)
    t = Trainer(make_config("toy-style", steps=16 * 32 * 2, seed=0), env=env)
    stats = t.iterate()
    st = t.storage
    assert stats["health/nonfinite_envs"] == 4.0
    assert [(s, ids) for s, ids, _ in env.resets] == [(6, [3]), (10, [7]), (13, [1, 2])]  # t counts after the step
    for tensor in (st.obs, st.task_rewards, st.amp_obs, st.next_values, st.rewards, st.advantages, st.returns):
        assert bool(torch.isfinite(tensor).all())
    for step, i, _, _ in faults:  # each broken env ended as a termination (no bootstrap), its row zeroed
        assert st.dones[step, i] and st.terminated[step, i]
    assert st.task_rewards[9, 7] == 0.0 and torch.all(st.amp_obs[12, 1] == 0.0)
    assert torch.equal(st.obs[6, 3], env.resets[0][2][0])  # the next step starts from the reset observation
    assert torch.equal(st.obs[13, 1:3], env.resets[2][2])
    assert "health/nonfinite_envs" not in t.iterate()  # counted per iteration: none in the next one


class _FailRecorder(_Injector):
    """Keeps each step's ``extras["sim_failed"]`` of the real environment it wraps."""

    def step(self, actions):
        obs, r, dones, extras = super().step(actions)
        self.failed.append(extras["sim_failed"].clone())
        return obs, r, dones, extras


def test_physics_pushed_to_blow_up_is_reset_in_the_simulator_and_counted():
    # one 33 ms physics step per control step: the PD servos are unstable and MuJoCo resets many environments
    cfg = make_config("humanoid-imitate", num_envs=8, rollout_steps=16, total_steps=8 * 16 * 2, seed=0,
                      eval_every=0, **{"env_config.sim_hz": 30.0, "env_config.threads": 1})  # fmt: skip
    from ampkit.train.builders import make_train_env

    env = _FailRecorder(make_train_env(cfg), [])
    env.failed = []
    t = Trainer(cfg, env=env)
    stats = t.iterate()
    failed = torch.stack(env.failed)
    assert stats["health/sim_resets"] == float(failed.sum()) >= 10  # measured: 27 of 128 env steps at seed 0
    assert bool(t.storage.terminated[failed].all())  # each blow-up ended its episode as a termination
    assert all(bool(torch.isfinite(p).all()) for p in t.policy.parameters())
    assert bool(torch.isfinite(t.storage.obs).all()) and "health/nonfinite_envs" not in stats


def test_nonfinite_weights_stop_the_run_and_keep_the_last_checkpoint(tmp_path):
    run = tmp_path / "run"
    cfg = make_config("toy-style", steps=64 * 32 * 6, seed=0, checkpoint_every=2)
    t = Trainer(cfg, run)
    t.cfg = make_config("toy-style", steps=64 * 32 * 2, seed=0, checkpoint_every=2)  # stop after 2 iterations
    t.train(progress=False)
    before = (run / CHECKPOINT_NAME).read_bytes()
    t.cfg = cfg
    with torch.no_grad():
        next(iter(t.prior.discs.parameters())).view(-1)[0] = NAN  # a discriminator weight goes NaN
    t.collect()
    fake = t.storage.amp_obs.reshape(-1, t.env.amp_obs_dim)
    assert t.compute_rewards(fake)["reward/style"] == 0.0  # every style reward was NaN: zeroed
    assert t.health.take()["health/nonfinite_style_rewards"] == 64 * 32
    with pytest.raises(NonFiniteError, match="the discriminator's weights became NaN or inf"):
        t.train(progress=False)
    assert (run / CHECKPOINT_NAME).read_bytes() == before  # the last good checkpoint is untouched
    _, state = load_checkpoint(run)
    assert int(state["iteration"]) == 2


def test_save_refuses_a_nonfinite_state(tmp_path):
    t = Trainer(make_config("toy-style", steps=64 * 32, seed=0), tmp_path)
    t.save()
    before = (tmp_path / CHECKPOINT_NAME).read_bytes()
    with torch.no_grad():
        t.policy.log_std.fill_(INF)
    with pytest.raises(NonFiniteError, match=r"checkpoint.pt: not written.*policy\.log_std"):
        t.save()
    assert (tmp_path / CHECKPOINT_NAME).read_bytes() == before


def test_cli_reports_a_diverging_run_without_a_traceback_or_a_checkpoint(tmp_path, capsys):
    run = tmp_path / "run"
    args = ["--env", "toy-style", "--steps", "20000", "--run-dir", str(run), "--no-progress",
            "--set", "ppo.learning_rate=1000", "--set", "ppo.max_grad_norm=1e30"]  # fmt: skip
    assert cli.main(["train", *args]) == 2
    err = capsys.readouterr().err
    assert "error: iteration 3: every PPO step of the last 3 iterations had a NaN or inf loss" in err
    assert "Traceback" not in err
    assert not (run / CHECKPOINT_NAME).exists()


def test_a_resumed_run_keeps_counting_the_iterations_whose_ppo_steps_were_all_skipped(tmp_path):
    t = Trainer(make_config("toy-style", steps=64 * 32 * 4, seed=0), tmp_path)
    t.health.skipped_in_a_row = 2  # two iterations in a row with every PPO step skipped, then a checkpoint
    t.save()
    resumed = Trainer.resume(tmp_path)
    assert resumed.health.skipped_in_a_row == 2
    all_skipped = {"ppo/steps": 0.0, "ppo/skipped_steps": 16.0}
    with pytest.raises(NonFiniteError, match="every PPO step of the last 3 iterations"):  # max_skipped_iterations 3
        resumed.health.check_update(resumed.iteration, all_skipped, {"policy": resumed.policy})
