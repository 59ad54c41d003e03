"""Shared test setup: deterministic, denormal-free torch on the CPU; headless rendering."""

import os

import torch

os.environ.setdefault("MUJOCO_GL", "egl")
torch.set_flush_denormal(True)  # denormals once slowed a PPO update 10x on this machine
