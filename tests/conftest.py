"""Shared test setup: deterministic, denormal-free torch on the CPU; headless rendering."""

import os

import pytest
import torch

os.environ.setdefault("MUJOCO_GL", "egl")
torch.set_flush_denormal(True)  # denormals once slowed a PPO update 10x on this machine
# The suite's networks are small: one intra-op thread is faster than two here, and it keeps
# torch from fighting MuJoCo's stepping threads (and other jobs) for the two cores.
torch.set_num_threads(1)


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Every test starts on one torch thread (a Trainer sets its own count and may leave it changed)."""
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(1)


def registered_env_params(exclude: tuple[str, ...] = ()) -> list:
    """Every registered environment as a pytest param; those needing motion_imitation's dog clips skip without them."""
    from ampkit.envs import list_envs
    from ampkit.motion.formats import dog_json

    names, why = dog_json.available_clips()
    out = []
    for e in list_envs():
        if e.name in exclude:
            continue
        clips = [c.split("_", 1)[1] if c.startswith("a1_") else c for c in getattr(e.env_config, "clips", ())]
        needs = [c for c in clips if c in dog_json.CLIP_NAMES and c not in names]  # a1_<clip> retargets a dog clip
        out.append(pytest.param(e.name, marks=pytest.mark.skipif(bool(needs), reason=why)))
    return out
