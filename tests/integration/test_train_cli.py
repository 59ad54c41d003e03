import inspect
import json
import subprocess
import sys

import pytest
import torch

from ampkit import cli
from ampkit.envs.toy_style import ToyStyleConfig
from ampkit.errors import ConfigError
from ampkit.rl.config import PPOConfig
from ampkit.train import commands
from ampkit.train.checkpoint import CHECKPOINT_NAME, CONFIG_NAME, load_checkpoint
from ampkit.train.config import TrainConfig, load_config, parse_set, resolved
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer


def test_train_then_eval_json(tmp_path, capsys, monkeypatch):
    from independent_metrics import frechet_distance

    from ampkit.train import rollout

    run = tmp_path / "run"
    args = ["--env", "toy-style", "--steps", "4096", "--run-dir", str(run), "--seed", "1", "--no-progress"]
    rc = cli.main(["train", *args])
    assert rc == 0
    files = sorted(p.name for p in run.iterdir())
    assert CHECKPOINT_NAME in files and CONFIG_NAME in files and "metrics.jsonl" in files and "tb" in files
    assert not [f for f in files if f.endswith(".tmp")]  # atomic writes leave no temporaries
    assert "learning_curves.png" in files  # issue 6: the learning-curve PNG is written at the end of training
    from PIL import Image

    with Image.open(run / "learning_curves.png") as im:  # two 6-inch panel columns, 3.2-inch rows, 100 dpi
        assert im.size[0] == 1200 and im.size[1] % 320 == 0 and im.size[1] >= 640
    assert any(p.name.startswith("events.out.tfevents") for p in (run / "tb").iterdir())
    cfg, state = load_checkpoint(run)  # weights_only=True
    assert cfg.env == "toy-style" and cfg.seed == 1 and cfg.total_steps == 4096
    assert state["steps"] == 4096 and "prior" in state and "0.normalizer.mean" in state["prior"]["discs"]
    lines = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]
    for key in ("perf/steps_per_s", "reward/task", "reward/style", "disc/acc_real", "disc/acc_fake"):
        assert key in lines[-1]
    # the batch style distance every style_distance_every (10) iterations, from the first: 2 iterations here
    assert [("train/style_distance" in x) for x in lines] == [True, False]
    pairs = []  # the windows the eval's style distance compares, kept to recompute it
    distance = rollout.style_distance

    def kept(policy, reference, *args, **kwargs):
        pairs.append((policy, reference))
        return distance(policy, reference, *args, **kwargs)

    monkeypatch.setattr(rollout, "style_distance", kept)
    capsys.readouterr()
    assert cli.main(["eval", str(run), "--json", "--num-envs", "8"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)  # exactly one JSON object on stdout; the stage on stderr
    assert captured.err.startswith(f"eval {run}: 1/1 8 environments from their resets, two episode lengths of steps")
    # 8 envs x 2 episode lengths (200 steps) of policy windows against as many reference windows, by scipy
    ((pol, ref),) = pairs
    assert pol.shape == ref.shape == (1600, 4)
    assert out["style_distance"] == pytest.approx(frechet_distance(pol, ref), rel=1e-9)
    # Episodes run to the 100-step time limit unless they terminate (stray 6 m from the goal) earlier. None
    # terminates (measured): each env's first episode (its clock starts staggered) ends by step 100 and is
    # left out, the next one, counted, 100 steps later, by step 200: 8 episodes of 100 steps.
    assert out["episode_length"] <= 100 and (out["episode_length"] == 100) == (out["fall_rate"] == 0)
    assert (out["fall_rate"], out["episode_length"], out["episodes"]) == (0.0, 100.0, 8)
    assert "task_return" in out and out["steps_trained"] == 4096


def test_a_new_run_into_a_directory_that_holds_one_is_refused_and_the_old_run_kept(tmp_path, capsys):
    run = tmp_path / "run"
    args = ["train", "--env", "toy-style", "--steps", "512", "--run-dir", str(run), "--no-progress"]
    small = ["--set", "num_envs=16", "--set", "rollout_steps=16"]
    assert cli.main([*args, *small]) == 0
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    capsys.readouterr()
    assert cli.main([*args, "--seed", "3", *small]) == 2
    err = capsys.readouterr().err
    assert f"--run-dir {run}: holds a run already (checkpoint.pt)" in err and f"--resume {run}" in err
    assert {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()} == before


def test_eval_json_from_the_installed_command(tmp_path):
    run = tmp_path / "run"
    Trainer(make_config("toy-style", steps=2048, seed=0), run).train(progress=False)
    exe = [sys.executable, "-m", "ampkit.cli"]
    res = subprocess.run(
        [*exe, "eval", str(run), "--json", "--num-envs", "4", "--steps", "20"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert set(out) >= {"style_distance", "task_return", "episode_length"}


def test_config_saved_beside_checkpoint_round_trips(tmp_path):
    cfg = make_config("toy-style", steps=2048, seed=4, **{"amp.loss": "lsgan", "amp.reward_kind": "lsgan"})
    Trainer(cfg, tmp_path).train(progress=False)
    saved = load_config(tmp_path / CONFIG_NAME)
    assert saved == resolved(cfg) and saved.env_config == ToyStyleConfig()  # the environment's config too
    assert load_checkpoint(tmp_path)[0] == saved  # the checkpoint carries the same config


def test_envs_lists_toy(capsys):
    assert cli.main(["envs"]) == 0
    out = capsys.readouterr().out
    assert "toy-style" in out and "point" in out and "reach goals" in out


def test_bad_input_is_a_clean_error(tmp_path, capsys):
    assert cli.main(["train", "--env", "nope", "--steps", "10", "--run-dir", str(tmp_path)]) == 2
    assert "nope" in capsys.readouterr().err
    assert cli.main(["eval", str(tmp_path / "missing"), "--json"]) == 2
    assert "checkpoint" in capsys.readouterr().err


def test_default_train_is_humanoid_walk():
    sig = inspect.signature(commands.train)
    assert sig.parameters["env"].default == "humanoid-imitate"  # issue 6: `ampkit train` trains the walk
    assert make_config("toy-style").total_steps <= 200_000  # a short default budget for `make train`


def test_policy_and_discriminator_have_separate_optimisers():
    t = Trainer(make_config("toy-style", steps=2048, seed=0))
    pol = {id(p) for g in t.policy_opt.param_groups for p in g["params"]}
    assert t.prior is not None and list(t.prior.optimizers) == ["0"]
    disc_opt = t.prior.optimizers["0"]
    dis = {id(p) for g in disc_opt.param_groups for p in g["params"]}
    assert pol == {id(p) for p in t.policy.parameters()}
    assert dis == {id(p) for p in t.prior.parameters()}
    assert not pol & dis
    assert t.policy_opt is not disc_opt
    # a discriminator update leaves the policy untouched
    t.collect()
    before = [p.detach().clone() for p in t.policy.parameters()]
    t.update_discriminator(t.storage.amp_obs.reshape(-1, t.env.amp_obs_dim))
    assert all(torch.equal(a, b) for a, b in zip(before, t.policy.parameters(), strict=True))


class _Recorder:
    """Wraps an env and keeps every step's extras, to check what the trainer stores."""

    def __init__(self, env):
        self.env = env
        self.log = []
        for k in ("num_envs", "obs_dim", "action_dim", "amp_obs_dim", "max_episode_length", "dt"):
            setattr(self, k, getattr(env, k))

    def reset(self):
        return self.env.reset()

    def sample_reference_amp_obs(self, n, generator=None):
        return self.env.sample_reference_amp_obs(n, generator)

    def step(self, actions):
        obs, r, dones, extras = self.env.step(actions)
        self.log.append((obs.clone(), dones.clone(), {k: v.clone() for k, v in extras.items()}))
        return obs, r, dones, extras


def test_trainer_bootstraps_from_terminal_obs_and_stores_pre_reset_amp_obs():
    from ampkit.envs.toy_style import ToyStyleConfig, ToyStyleEnv

    env = _Recorder(ToyStyleEnv(16, seed=0, cfg=ToyStyleConfig(max_episode_length=8)))
    t = Trainer(make_config("toy-style", steps=16 * 32, seed=0), env=env)
    t.collect()
    st = t.storage
    dones = torch.stack([d for _, d, _ in env.log])
    time_outs = torch.stack([e["time_outs"] for _, _, e in env.log])
    assert dones.any() and time_outs.any()
    assert torch.equal(st.dones, dones)
    assert torch.equal(st.terminated, dones & ~time_outs)
    with torch.no_grad():
        for step, (obs, d, extras) in enumerate(env.log):
            assert torch.allclose(st.next_values[step], t.policy.value(extras["terminal_obs"]))
            assert torch.equal(st.amp_obs[step], extras["amp_obs"])
            if d.any():  # for a finished episode that is not the value of the post-reset observation
                assert not torch.allclose(st.next_values[step][d], t.policy.value(obs)[d])


def test_set_overrides_any_config_field_with_its_type(tmp_path, capsys):
    over = parse_set(TrainConfig, ["amp.w_style=0.3", "ppo.gamma=0.95", "amp.hidden=512,256", "ppo.learn_std=false",
                                   "num_envs=8"])  # fmt: skip
    assert over == {"amp.w_style": 0.3, "ppo.gamma": 0.95, "amp.hidden": (512, 256), "ppo.learn_std": False,
                    "num_envs": 8}  # fmt: skip
    cfg = make_config("toy-style", **over)
    assert cfg.amp.w_style == 0.3 and cfg.ppo.gamma == 0.95 and cfg.amp.hidden == (512, 256) and cfg.num_envs == 8
    with pytest.raises(ConfigError, match=r"--set ppo\.gama: PPOConfig has no field 'gama'"):
        parse_set(TrainConfig, ["ppo.gama=0.9"])
    with pytest.raises(ConfigError, match=r"--set env_config\.randomization\.push_interval: .* 'push_interval_s'"):
        parse_set(TrainConfig, ["env_config.randomization.push_interval=2"])  # the whole key, the real name
    with pytest.raises(ConfigError, match="expected float"):
        parse_set(TrainConfig, ["ppo.gamma=high"])
    with pytest.raises(ConfigError, match="FIELD=VALUE"):
        parse_set(TrainConfig, ["ppo.gamma"])
    run = tmp_path / "run"
    assert cli.main(["train", "--env", "toy-style", "--steps", "2048", "--run-dir", str(run), "--no-progress",
                     "--set", "ppo.gamma=0.9", "--set", "amp.w_style=0.25"]) == 0  # fmt: skip
    saved, _ = load_checkpoint(run)
    assert saved.ppo.gamma == 0.9 and saved.amp.w_style == 0.25 and saved.amp.w_task == 0.5
    assert cli.main(["train", "--resume", str(run), "--set", "ppo.gamma=0.5"]) == 2  # a clear error, nothing written
    assert load_checkpoint(run)[0].ppo.gamma == 0.9
    capsys.readouterr()
    # the other flags a resume would drop are refused too, by name
    assert cli.main(["train", "--resume", str(run), "--threads", "2", "--run-dir", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "--threads, --run-dir: a resumed run keeps its own config and directory" in err
    assert not (tmp_path / "x").exists() and load_checkpoint(run)[0].threads == saved.threads


def test_set_refuses_wrong_counts_nan_and_sections_without_defaults_and_a_whole_section_wins():
    with pytest.raises(ConfigError, match="env_config.task.speed_range takes 2 values separated by commas, got 1"):
        parse_set(TrainConfig, ["env_config.task.speed_range=1.0"])
    with pytest.raises(ConfigError, match="takes 2 values separated by commas, got 3"):
        parse_set(TrainConfig, ["env_config.task.location_radius=1,2,3"])
    assert parse_set(TrainConfig, ["amp.hidden=512,256,128"]) == {"amp.hidden": (512, 256, 128)}  # any count
    with pytest.raises(ConfigError, match="ppo.entropy_coef takes a number, not NaN"):
        parse_set(TrainConfig, ["ppo.entropy_coef=nan"])
    with pytest.raises(ConfigError, match=r"no defaults for start, end, threshold.*curriculum=none to turn it off"):
        parse_set(TrainConfig, ["curriculum=default"])
    with pytest.raises(ConfigError, match=r"ppo=default for its defaults, or set its fields") as e:
        parse_set(TrainConfig, ["ppo=none"])  # not optional: no "=none" offered
    assert "ppo=none to turn it off" not in str(e.value)
    with pytest.raises(ConfigError, match="env_config is one of several config sections; set its fields"):
        parse_set(TrainConfig, ["env_config=default"])
    with pytest.raises(ConfigError, match=r"ppo.actor_hidden: must be layer widths >= 1"):
        make_config("toy-style", **{"ppo.actor_hidden": (0,)})
    with pytest.raises(ConfigError, match=r"--set env_config\.randomization\.friction\.high="):
        make_config("humanoid-imitate", **{"env_config.randomization.friction.low": 0.5})
    # a whole section replaces the recipe's fields of it (toy-style's recipe sets ppo.learning_rate and widths)
    assert make_config("toy-style", ppo=PPOConfig()).ppo == PPOConfig()
    assert make_config("humanoid-imitate", preset="paper").amp.grad_penalty == 5.0  # the paper's w_gp / 2


def test_train_names_the_clips_that_train_without_early_termination():
    roll = make_config("humanoid-imitate", clips=("humanoid3d_walk", "humanoid3d_roll"))
    note = commands.termination_note(roll)
    assert note is not None and note.startswith("early termination off for humanoid3d_roll:")
    assert "humanoid3d_walk" not in note
    assert commands.termination_note(make_config("humanoid-imitate")) is None  # walk terminates on a fall
    explicit = make_config("humanoid-imitate", clips=("humanoid3d_roll",), **{"env_config.early_termination": (True,)})
    assert commands.termination_note(explicit) is None  # the run's own choice: nothing to announce
    assert commands.termination_note(make_config("toy-style")) is None


def test_resuming_a_finished_run_says_so_and_writes_nothing(tmp_path, capsys):
    # it skipped the loop, rewrote the checkpoint with a lowered budget and printed "trained ... steps"
    run = tmp_path / "run"
    assert cli.main(["train", "--env", "toy-style", "--steps", "2048", "--run-dir", str(run), "--no-progress"]) == 0
    before = (run / "checkpoint.pt").read_bytes()
    capsys.readouterr()
    for extra in ([], ["--steps", "1024"]):
        assert cli.main(["train", "--resume", str(run), "--no-progress", *extra]) == 0
        out = capsys.readouterr().out
        assert "already trained 2,048 env steps, which meets the budget of" in out and "trained 2048" not in out
        assert (run / "checkpoint.pt").read_bytes() == before
    assert load_checkpoint(run)[0].total_steps == 2048
    # killed after its last checkpoint: the dead trainer's lock file is cleared, as a resume that trains clears it
    import socket

    (run / "train.lock").write_text(json.dumps({"pid": 999_999_999, "host": socket.gethostname()}))
    (run / ".checkpoint.pt.x1y2z3.tmp").write_bytes(b"half")  # and a write it did not finish
    assert cli.main(["train", "--resume", str(run), "--no-progress"]) == 0
    assert sorted(p.name for p in run.iterdir() if p.name.startswith((".", "train.lock"))) == []


def test_a_foreign_policy_state_and_an_unmakeable_folder_are_one_line_errors(tmp_path, capsys):
    # load_run_policy guarded only the keys: a policy state of other shapes was a RuntimeError traceback in
    # eval, render and export; a folder that cannot be made (mkdir before the atomic write) a raw OSError
    run = tmp_path / "run"
    assert cli.main(["train", "--env", "toy-style", "--steps", "2048", "--run-dir", str(run), "--no-progress"]) == 0
    ckpt = run / "checkpoint.pt"
    state = torch.load(ckpt, weights_only=True)
    first = next(k for k in state["policy"] if k.endswith("weight"))
    state["policy"][first] = torch.zeros(3, 3)
    torch.save(state, ckpt)
    capsys.readouterr()
    assert cli.main(["eval", str(run), "--json", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"{ckpt}: its 'policy' state does not fit the policy its config describes (RuntimeError" in err
    assert cli.main(["motion", "export", "humanoid3d_walk", "-o", "/proc/1/sub/w.npz"]) == 2
    assert capsys.readouterr().err.strip() == "ampkit motion export: error: /proc/1/sub: No such file or directory"
