"""Fall-rate counting and the episode pose error, on scripted episodes with hand-worked numbers."""

import dataclasses
import math

import pytest
import torch

from ampkit import rotations as R
from ampkit.eval import character_eval
from ampkit.eval.character_eval import EvalConfig, evaluate_character
from ampkit.eval.episodes import Episode, heading_local_positions, pose_error
from ampkit.state import BodyState
from ampkit.train.rollout import evaluate_policy


class ScriptedEnv:
    """Two environments whose episodes end at scripted steps: ``ends[e] = {step: terminated?}`` (steps from 1).

    Env 0 earns 1 per step, env 1 earns 0.5. An end that is not a termination is a time-out.
    """

    num_envs, obs_dim, action_dim, amp_obs_dim, max_episode_length = 2, 1, 1, 2, 5

    def __init__(self, ends):
        self.ends, self.t = ends, 0

    def reset(self):
        return torch.zeros(2, 1)

    def sample_reference_amp_obs(self, n, generator=None):
        return torch.randn(n, 2, generator=torch.Generator().manual_seed(n))

    def step(self, actions):
        self.t += 1
        end = [self.ends[e].get(self.t) for e in range(2)]
        dones = torch.tensor([x is not None for x in end])
        time_outs = torch.tensor([x is False for x in end])
        extras = {"amp_obs": torch.ones(2, 2), "time_outs": time_outs, "safety/torque": torch.tensor(2.0)}
        return torch.zeros(2, 1), torch.tensor([1.0, 0.5]), dones, extras


class StillPolicy:
    def act(self, obs, deterministic=False):
        return torch.zeros(obs.shape[0], 1), None, None


def test_reset_based_fall_rate_counts_the_episodes_begun_early_enough_to_end_inside():
    # Env 0 ends at steps 2 (fall), 5 (fall) and 9 (time-out); env 1 at 4 (time-out) and 8 (fall); 10 steps,
    # episodes at most 5 long: the episodes begun by step 10 - 5 = 5 count, however they end. Env 0's begin
    # at 0 (steps 1-2: return 2, fall), 2 (steps 3-5: 3, fall) and 5 (steps 6-9: 4, time-out); env 1's at 0
    # (steps 1-4: return 2, time-out) and 4 (steps 5-8: 2, fall). Not counted: env 0's from 9, env 1's from 8.
    env = ScriptedEnv([{2: True, 5: True, 9: False}, {4: False, 8: True}])
    ev = evaluate_policy(StillPolicy(), env, num_steps=10)
    assert ev["episodes"] == 5
    assert ev["fall_rate"] == pytest.approx(3 / 5, rel=1e-6)  # a float32 mean
    assert ev["episode_length"] == pytest.approx((2 + 3 + 4 + 4 + 4) / 5, rel=1e-6)
    assert ev["task_return"] == pytest.approx((2 + 3 + 4 + 2 + 2) / 5, rel=1e-6)
    assert ev["task_reward_per_step"] == pytest.approx((10 * 1.0 + 10 * 0.5) / 20, abs=1e-12)
    assert ev["safety/torque"] == pytest.approx(2.0, abs=1e-12)  # the per-step mean of a constant 2
    # every termination counts here: the falls at 2, 5 and 8 over 2 x 10 steps
    assert ev["terminations_per_step"] == 3 / 20
    # A window shorter than an episode: no episode is sure to end inside it, so no fall rate rather than 0 ...
    quiet = evaluate_policy(StillPolicy(), ScriptedEnv([{3: True}, {}]), num_steps=4)
    assert quiet["episodes"] == 0 and math.isnan(quiet["fall_rate"])
    assert quiet["terminations_per_step"] == 1 / 8  # ... but the fall at step 3 is seen
    # ... and one of 6 steps counts the episodes from the reset (begun at 0 <= 6 - 5): env 0's fall at 3 only
    six = evaluate_policy(StillPolicy(), ScriptedEnv([{3: True}, {}]), num_steps=6)
    assert six["episodes"] == 1 and six["fall_rate"] == 1.0


def test_episodes_whose_clock_ran_before_the_reset_do_not_count():
    # env.steps after the reset: env 0's episode has run 3 steps already (a staggered clock), env 1's none.
    # Env 0 ends at 2 (its begun episode: left out) and 5 (fall, begun at 2); env 1 at 4 (time-out, begun at 0).
    env = ScriptedEnv([{2: False, 5: True}, {4: False}])
    env.steps = torch.tensor([3, 0])
    ev = evaluate_policy(StillPolicy(), env, num_steps=10)
    assert ev["episodes"] == 2 and ev["fall_rate"] == pytest.approx(0.5)
    assert ev["episode_length"] == pytest.approx((3 + 4) / 2)


@pytest.fixture(scope="module")
def walk_env():
    from ampkit.envs import make_env

    return make_env("humanoid-imitate", 4, 0, threads=1)


def test_episode_fall_rate_and_falls_from_the_clip_start(walk_env, monkeypatch):
    # phases=2, rsi=2: episodes from t = 0, from half the clip and from two random phases. Each one
    # replays the reference (so the pose error is 0) with a scripted fallen flag per frame.
    env = walk_env
    falls = {}

    def scripted(policy, env_, clips, times, steps, goal="task"):
        eps = []
        for i in range(len(clips)):
            t = times[i] + torch.arange(steps + 1, dtype=torch.float64) * env.dt
            ref = env.lib.sample(clips[i].repeat(steps + 1), t)
            fallen = torch.zeros(steps + 1, dtype=torch.bool)
            fallen[falls[i]] = True
            eps.append(Episode(policy=ref, reference=ref, fallen=fallen, task_rewards=torch.zeros(steps),
                               amp_obs=torch.zeros(steps, env.amp_obs_dim), task_speed=torch.zeros(steps),
                               target_speed=torch.zeros(steps), fps=30.0, character="humanoid", clip="walk",
                               clip_id=int(clips[i]), start_time=float(times[i]), clip_period=None))  # fmt: skip
        return eps

    monkeypatch.setattr(character_eval, "run_episodes", scripted)
    cfg = EvalConfig(seconds=1.0, phases=2, rsi=2, style=False, classifier=False)
    # The t = 0 episode falls from frame 10 on, the half-clip one never, the first random one only at
    # its last frame, the other never: 2 of 4 fell, and the one from the clip start did.
    falls.update({0: slice(10, None), 1: slice(0, 0), 2: slice(-1, None), 3: slice(0, 0)})
    out = evaluate_character(None, env, cfg)
    assert out["episodes"] == 4 and out["fall_rate"] == 0.5 and out["fell_from_clip_start"] == 1.0
    assert out["pose_error_dtw"] == 0.0 and any("falls in 50%" in f for f in out["flags"])
    # Only the random-phase ones fall: 2 of 4, none from the clip start.
    falls.update({0: slice(0, 0), 1: slice(0, 0), 2: slice(3, 4), 3: slice(30, 31)})
    out = evaluate_character(None, env, cfg)
    assert out["fall_rate"] == 0.5 and out["fell_from_clip_start"] == 0.0
    falls.update({i: slice(0, 0) for i in range(4)})
    out = evaluate_character(None, env, cfg)
    assert out["fall_rate"] == 0.0 and not any("falls" in f for f in out["flags"])


def _state(root_pos, canonical, rel):
    """One humanoid-like frame: root link rotation ``canonical * conj(heading_offset)``, bodies at root + ``rel``."""
    s = math.sqrt(0.5)
    offset = torch.tensor([s, -s, 0.0, 0.0], dtype=torch.float64)  # the humanoid's: root link y-up
    root_rot = R.quat_mul(canonical, R.quat_conj(offset))
    root = torch.tensor(root_pos, dtype=torch.float64)
    bodies = torch.cat((root[None], root + torch.tensor(rel, dtype=torch.float64)))
    n = len(bodies)
    return BodyState(root_pos=root[None], root_rot=root_rot[None], root_lin_vel=torch.zeros(1, 3),
                     root_ang_vel=torch.zeros(1, 3), dof_pos=torch.zeros(1, 0), dof_vel=torch.zeros(1, 0),
                     body_pos=bodies[None], body_rot=torch.tensor([[[1.0, 0, 0, 0]] * n]))  # fmt: skip


def _repeat(state, frames):
    return BodyState(**{k: v.expand(frames, *v.shape[1:]).clone() for k, v in state.as_dict().items()})


def test_episode_pose_error_by_hand_in_each_characters_heading_frame():
    s = math.sqrt(0.5)
    offset = (s, -s, 0.0, 0.0)
    z, x = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64), torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)
    # Reference: facing +x (canonical frame = identity), body A 1 m ahead and 0.5 m up, B 1 m to the left.
    ref = _state([0.0, 0.0, 0.9], torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=torch.float64),
                 [[1.0, 0.0, 0.5], [0.0, 1.0, 0.0]])  # fmt: skip
    # Policy: elsewhere, facing +y (yaw 90 deg) and rolled 30 deg about its forward axis (the roll leaves the
    # heading at 90 deg). World offsets rotate back by -90 deg about z, (dx, dy, dz) -> (dy, -dx, dz):
    # A at (0, 1, 0.5) is (1, 0, 0.5) locally, as in the reference; B at (-1, 0.3, 0) is (0.3, 1, 0): 0.3 m off.
    canon = R.quat_mul(R.quat_from_axis_angle(z, torch.tensor(math.pi / 2, dtype=torch.float64)),
                       R.quat_from_axis_angle(x, torch.tensor(math.pi / 6, dtype=torch.float64)))  # fmt: skip
    pol = _state([5.0, -1.0, 0.8], canon, [[0.0, 1.0, 0.5], [-1.0, 0.3, 0.0]])
    local = torch.from_numpy(heading_local_positions(pol, offset)[0])
    torch.testing.assert_close(local, torch.tensor([[0.0, 0, 0], [1.0, 0, 0.5], [0.3, 1, 0]], dtype=torch.float64))
    # 301 frames each (10 s at 30 Hz) of the held poses: every frame pair costs (0 + 0.3) / 2 = 0.15 m.
    assert pose_error(_repeat(pol, 301), _repeat(ref, 301), offset) == pytest.approx(0.15, rel=1e-9)


def test_a_clip_that_does_not_loop_is_judged_over_its_own_span(walk_env, monkeypatch):
    # The policy walks the walk clip on for 1 s; the reference is that clip cut at 0.5 s (no loop), so past
    # 0.5 s it holds its last frame. Over the clip's span the two are the same motion (ratios 1); over the
    # whole second the held reference would travel half as far, and the policy read twice its pace.
    env = walk_env

    def scripted(policy, env_, clips, times, steps, goal="task"):
        eps = []
        for i in range(len(clips)):
            start = 0.0 if i == 0 else 0.49  # the second: 0.01 s before the clip's end, one frame within it
            k = start + torch.arange(steps + 1, dtype=torch.float64) * env.dt
            walked = env.lib.sample(torch.zeros(steps + 1, dtype=torch.long), k)
            held = env.lib.sample(torch.zeros(steps + 1, dtype=torch.long), k.clamp(max=0.5))
            eps.append(Episode(policy=walked, reference=held, fallen=torch.zeros(steps + 1, dtype=torch.bool),
                               task_rewards=torch.zeros(steps), amp_obs=torch.zeros(steps, env.amp_obs_dim),
                               task_speed=torch.zeros(steps), target_speed=torch.zeros(steps), fps=1.0 / env.dt,
                               character="humanoid", clip="walk", clip_id=0, start_time=start, clip_period=None,
                               clip_duration=0.5))  # fmt: skip
        return eps

    monkeypatch.setattr(character_eval, "run_episodes", scripted)
    ep = scripted(None, env, torch.zeros(1), torch.zeros(1), 30)[0]
    assert env.dt == pytest.approx(1 / 30) and ep.clip_frames == 16  # frames at 0, 1/30, ..., 15/30 = 0.5 s
    assert ep.within_clip()[1].root_pos.shape[0] == 16
    looped = dataclasses.replace(ep, clip_period=1.2)
    assert looped.clip_frames == 31  # a looping clip goes on: every frame
    late = scripted(None, env, torch.zeros(2), torch.zeros(2), 30)[1]
    assert late.clip_frames == 1 and late.within_clip()[0].root_pos.shape[0] == 4  # 0.49 s: its next frame is past
    # two episodes: the late one's frames would read several times the pace (the reference moves 0.01 s); left out
    out = evaluate_character(None, env, EvalConfig(seconds=1.0, phases=2, rsi=0, style=False, classifier=False))
    assert out["episodes"] == 2
    assert out["speed_ratio"] == pytest.approx(1.0, abs=1e-9) and out["pose_error_dtw"] == pytest.approx(0.0)
    assert out["cadence_ratio"] == pytest.approx(1.0) or math.isnan(out["cadence_ratio"])
