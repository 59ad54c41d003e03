import dataclasses

import pytest

from ampkit.errors import ConfigError
from ampkit.train.config import AMPConfig, PPOConfig, TrainConfig, from_dict, to_dict, with_overrides
from ampkit.train.recipes import make_config


def test_defaults_follow_the_design():
    a, p = AMPConfig(), PPOConfig()
    assert a.hidden == (1024, 512) and a.loss == "bce"
    assert (a.grad_penalty, a.logit_reg, a.weight_decay) == (5.0, 0.05, 1e-4)
    assert (a.reward_scale, a.w_task, a.w_style) == (2.0, 0.5, 0.5)
    assert a.replay_capacity >= 100_000 and a.updates_per_ppo_step == 1.0
    assert (p.clip, p.lam, p.gamma) == (0.2, 0.95, 0.99)


def test_configs_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        TrainConfig().seed = 3  # type: ignore[misc]


@pytest.mark.parametrize(
    "build,field",
    [
        (lambda: AMPConfig(loss="hinge"), "amp.loss"),
        (lambda: AMPConfig(reward_kind="exp"), "amp.reward_kind"),
        (lambda: AMPConfig(grad_penalty=-1.0), "amp.grad_penalty"),
        (lambda: AMPConfig(replay_fraction=1.5), "amp.replay_fraction"),
        (lambda: PPOConfig(gamma=1.5), "ppo.gamma"),
        (lambda: PPOConfig(clip=0.0), "ppo.clip"),
        (lambda: TrainConfig(num_envs=0), "num_envs"),
        (lambda: TrainConfig(num_envs=2, rollout_steps=1, ppo=PPOConfig(minibatches=4)), "ppo.minibatches"),
        (lambda: TrainConfig(num_envs=1, rollout_steps=4, ppo=PPOConfig(minibatches=4)), "ppo.minibatches"),
    ],
)
def test_validation_names_the_field(build, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        build()


def test_overrides_and_round_trip():
    cfg = with_overrides(TrainConfig(), {"seed": 3, "ppo.gamma": 0.9, "amp.hidden": (8, 8)})
    assert cfg.seed == 3 and cfg.ppo.gamma == 0.9 and cfg.amp.hidden == (8, 8) and cfg.ppo.clip == 0.2
    assert from_dict(TrainConfig, to_dict(cfg)) == cfg
    with pytest.raises(ConfigError, match="gama"):
        with_overrides(TrainConfig(), {"ppo.gama": 0.9})
    with pytest.raises(ConfigError, match="unknown"):
        from_dict(TrainConfig, {**to_dict(cfg), "bogus": 1})


def test_env_preset_then_user_values():
    cfg = make_config("toy-style", steps=1000, seed=5, **{"amp.enabled": False})
    assert cfg.env == "toy-style" and cfg.total_steps == 1000 and cfg.seed == 5 and not cfg.amp.enabled
    assert cfg.amp.hidden == (64, 64)  # the environment's small discriminator
    assert cfg.iterations == 1 and cfg.steps_per_iteration == 64 * 32


def test_every_registered_env_has_a_validated_recipe():
    from ampkit.envs import list_envs
    from ampkit.train.recipes import RECIPES, make_config, register_recipe

    assert sorted(RECIPES) == sorted(e.name for e in list_envs())
    assert make_config("humanoid-imitate").amp.w_style == 1.0 and make_config("quadruped-robust").amp.w_style == 0.45
    with pytest.raises(ConfigError, match="no field 'gama'"):
        register_recipe("my-env", {"ppo.gama": 0.9})  # a typo fails at registration, not at the first run
    assert "my-env" not in RECIPES


def test_fields_of_an_optional_section_that_is_off_start_from_its_defaults():
    from ampkit.envs.adaptive_starts import AdaptiveStartConfig
    from ampkit.train.config import parse_set

    over = parse_set(TrainConfig, ["env_config.adaptive_starts.uniform=0.25"])
    full = make_config("humanoid-imitate", **over)
    cfg = full.env_config
    assert cfg.adaptive_starts == AdaptiveStartConfig(uniform=0.25)  # the rest: the section's defaults
    assert from_dict(TrainConfig, to_dict(full)) == full  # a run's config.json brings it back on resume
    on = parse_set(TrainConfig, ["env_config.adaptive_starts=default"])["env_config.adaptive_starts"]
    assert on == AdaptiveStartConfig()
    assert parse_set(TrainConfig, ["env_config.adaptive_starts=none"]) == {"env_config.adaptive_starts": None}
    with pytest.raises(ConfigError, match=r"config section .*adaptive_starts=default .*adaptive_starts\.bin_seconds"):
        parse_set(TrainConfig, ["env_config.adaptive_starts=yes"])
    with pytest.raises(ConfigError, match="adaptive_starts.uniform"):
        make_config("humanoid-imitate", **parse_set(TrainConfig, ["env_config.adaptive_starts.uniform=2"]))


def test_an_off_section_with_required_fields_is_built_field_by_field_or_refused_naming_what_is_missing():
    from ampkit.envs.curriculum import CurriculumConfig
    from ampkit.envs.randomization import Range
    from ampkit.train.config import parse_set

    items = ["curriculum.target=task.goal_angle", "curriculum.start.low=-0.8", "curriculum.start.high=0.8",
             "curriculum.end.low=-3", "curriculum.end.high=3", "curriculum.threshold=200",
             "curriculum.patience=2"]  # fmt: skip
    full = make_config("humanoid-multistyle", **parse_set(TrainConfig, items))
    assert full.curriculum == CurriculumConfig(Range(-0.8, 0.8), Range(-3.0, 3.0), 200.0, patience=2,
                                               target="task.goal_angle")  # fmt: skip
    assert make_config("humanoid-multistyle").curriculum is None  # the registry's own stays off
    with pytest.raises(ConfigError, match=r"curriculum is not set; .*\['end', 'threshold'\]"):
        make_config("humanoid-multistyle", **parse_set(TrainConfig, items[:3]))
    with pytest.raises(ConfigError, match=r"curriculum.start is not set; .*\['high'\].*curriculum.start.high"):
        make_config("humanoid-multistyle", **parse_set(TrainConfig, [*items[:2], *items[3:]]))
    with pytest.raises(ConfigError, match="no curriculum section has a field 'treshold'.*'threshold'"):
        parse_set(TrainConfig, [*items[:-2], "curriculum.treshold=1"])


def test_one_named_style_of_a_multi_style_env_is_set_by_its_name():
    from ampkit.train.config import parse_set

    items = ["env_config.styles.walk.speed_kernel=2", "env_config.styles.jump.speed_range=0.4,0.9"]
    over = parse_set(TrainConfig, items)
    assert over == {"env_config.styles.walk.speed_kernel": 2.0, "env_config.styles.jump.speed_range": (0.4, 0.9)}
    full = make_config("humanoid-multistyle", **over)
    got = [(s.name, s.speed_kernel, s.speed_range) for s in full.env_config.styles]
    assert got == [("walk", 2.0, (0.5, 1.5)), ("run", 8.0, (2.5, 4.5)), ("jump", 8.0, (0.4, 0.9))]
    assert from_dict(TrainConfig, to_dict(full)) == full  # kept for resume
    with pytest.raises(ConfigError, match=r"no element named 'trot'.*\['walk', 'run', 'jump'\]"):
        make_config("humanoid-multistyle", **parse_set(TrainConfig, ["env_config.styles.trot.speed_kernel=4"]))
    with pytest.raises(ConfigError, match=r"CharacterStyle has no field 'kernel'"):
        parse_set(TrainConfig, ["env_config.styles.walk.kernel=4"])
    # a multi-style field on a one-style env: the error names the fields it has and the envs that have it
    with pytest.raises(ConfigError, match=r"CharacterEnvConfig has no field 'styles' .*; its fields are \["
                       r"'action_clip', .*; environments whose env_config has it: \['humanoid-multistyle', "
                       r"'quadruped-gaits', 'quadruped-multistyle', 'toy-multistyle'\] \(--env NAME\)"):  # fmt: skip
        make_config("humanoid-imitate", **parse_set(TrainConfig, ["env_config.styles.walk.speed_kernel=4"]))
    with pytest.raises(ConfigError, match=r"env_config\.styles\.walk\.FIELD=VALUE"):
        parse_set(TrainConfig, ["env_config.styles.walk=4"])
    with pytest.raises(ConfigError, match="speed_kernel=-1.0: must be positive"):
        make_config("humanoid-multistyle", **parse_set(TrainConfig, ["env_config.styles.run.speed_kernel=-1"]))


def test_a_styles_clips_set_by_name_rederive_the_envs_clips():
    from ampkit.train.config import parse_set

    # quadruped-gaits on a planted pace clip (ampkit motion export --plant): the union follows the styles
    over = parse_set(TrainConfig, ["env_config.styles.pace.clips=runs/planted/dog_pace.npz"])
    ec = make_config("quadruped-gaits", **over).env_config
    assert [s.clips for s in ec.styles] == [("runs/planted/dog_pace.npz",), ("dog_trot_planted",), ()]
    assert ec.clips == ("runs/planted/dog_pace.npz", "dog_trot_planted")
    # giving the union itself beside the styles is still checked against them
    with pytest.raises(ConfigError, match="takes its clips from its styles"):
        make_config("quadruped-gaits", **over, **{"env_config.clips": ("dog_pace", "dog_trot")})
