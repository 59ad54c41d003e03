"""Multi-AMP learns two commanded styles on toy-multistyle: each command produces its own style."""

import pytest
import torch

from ampkit.envs.toy_multistyle import ToyMultiStyleConfig, ToyMultiStyleEnv
from ampkit.eval.metrics import style_distance
from ampkit.eval.style_classifier import confusion_matrix, fit_style_classifier
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer


def rollout_under_command(policy, style, steps=100, seed=999):
    env = ToyMultiStyleEnv(64, seed, ToyMultiStyleConfig())
    env.force_style(style)
    obs = env.reset()
    windows, task_return = [], 0.0
    for _ in range(steps):
        with torch.no_grad():
            a, _, _ = policy.act(obs, deterministic=True)
        obs, r, _, extras = env.step(a)
        assert torch.equal(extras["style_ids"], torch.full((64,), style))
        windows.append(extras["amp_obs"])
        task_return += float(r.mean())
    return torch.cat(windows), task_return


@pytest.fixture(scope="module")
def trained():
    trainer = Trainer(make_config("toy-multistyle", seed=0))
    trainer.train(progress=False)
    return trainer


def test_each_command_produces_motion_closest_to_its_own_reference(trained):
    ref = ToyMultiStyleEnv(4, seed=7).sample_reference_amp_obs_styles(4000)
    dist = {}
    for s in (0, 1):
        w, ret = rollout_under_command(trained.policy, s)
        dist[s] = (style_distance(w, ref[0]), style_distance(w, ref[1]))
        print(f"\ncommand {s}: distance to style 0 / 1 = {dist[s][0]:.1f} / {dist[s][1]:.1f}, task return {ret:.1f}")
        assert ret > 99.0  # the task is still solved under both commands: measured 100.0, its maximum
    # measured (seed 0): command 0 at 9.3 from style 0 against 1616 from style 1 (0.006x); command 1 at
    # 38.3 from style 1 against 778 from style 0 (0.049x)
    assert dist[0][0] < 0.05 * dist[0][1]
    assert dist[1][1] < 0.25 * dist[1][0]


def test_an_independent_classifier_recognises_the_commanded_style(trained):
    ref_env = ToyMultiStyleEnv(4, seed=11)
    clf = fit_style_classifier(ref_env.sample_reference_amp_obs_styles(2000), steps=200)
    commanded, recognised = [], []
    for s in (0, 1):
        w, _ = rollout_under_command(trained.policy, s, steps=50)
        commanded.append(torch.full((w.shape[0],), s))
        recognised.append(clf.predict(w))
    m = confusion_matrix(torch.cat(commanded), torch.cat(recognised), 2)
    print(f"\nconfusion matrix (rows: commanded, columns: recognised)\n{m}")
    # fractions of the 50 steps x 64 envs of windows per command
    assert torch.allclose(m * 3200, (m * 3200).round(), rtol=0, atol=1e-6)
    assert m[0, 0] > 0.95 and m[1, 1] > 0.9  # measured 0.989, 0.953


def test_multi_style_state_round_trips(trained):
    state = trained.state_dict()
    assert set(state["prior"]["discs"]) and len(state["prior"]["replays"]) == 2
    fresh = Trainer(make_config("toy-multistyle", seed=0, **{"total_steps": 2048}))
    fresh.load_state_dict(state)
    for a, b in zip(trained.prior.parameters(), fresh.prior.parameters(), strict=True):
        assert torch.equal(a, b)
    assert torch.equal(fresh.prior.replays["1"].data, trained.prior.replays["1"].data)


def test_multi_style_metrics_agree_with_the_learned_styles(trained):
    from ampkit.eval.multistyle import multi_style_metrics

    env = ToyMultiStyleEnv(64, 5, ToyMultiStyleConfig())
    m = multi_style_metrics(trained.policy, env, steps=60)
    d = m["style_distance_matrix"]
    assert d[0][0] < 0.05 * d[0][1] and d[1][1] < 0.25 * d[1][0]  # measured 0.007x and 0.047x
    conf = torch.tensor(m["style_confusion"], dtype=torch.float64)
    assert conf.shape == (2, 2) and m["style_accuracy"] == pytest.approx(float(conf.diagonal().mean()), abs=1e-12)
    assert m["style_accuracy"] > 0.93  # measured 0.969
    assert env.command.forced is None  # commands are free again afterwards


def test_eval_cli_reports_the_confusion_matrix(tmp_path, capsys):
    import json

    from ampkit.cli import main

    run = tmp_path / "run"
    assert main(["train", "--env", "toy-multistyle", "--steps", "4096", "--run-dir", str(run), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["eval", str(run), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    conf = torch.tensor(out["style_confusion"], dtype=torch.float64)
    assert conf.shape == (2, 2) and torch.allclose(conf.sum(-1), torch.ones(2, dtype=conf.dtype))
    # fractions of the 100 steps x 64 envs of windows per command
    assert torch.allclose(conf * 6400, (conf * 6400).round(), rtol=0, atol=1e-6)
    assert out["style_accuracy"] == pytest.approx(float(conf.diagonal().mean()), abs=1e-12)
    assert len(out["style_distance_matrix"]) == 2 and all(len(row) == 2 for row in out["style_distance_matrix"])
