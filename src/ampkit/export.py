"""ONNX export of a trained policy: the deterministic action (the actor's mean) with the observation normaliser inside.

The exported graph maps raw observations ``obs [B, obs_dim]`` (float32, exactly what the
environment gives the policy) to ``action [B, action_dim]``, the action the environment takes
(for the characters, the PD targets are ``offset + action_scale * clamp(action, -action_clip,
action_clip)``, as in training: the scale and clip from the run's ``env_config`` in its config.json, the
offset the mean joint pose of its clips where ``action_offset`` is ``reference_mean``, else 0). The
running normaliser is frozen into constants: ``clamp((obs - mean) / sqrt(var + eps), -clip, clip)``.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Annotated, Any

import torch
import tyro
from torch import nn

from ampkit.errors import ConfigError
from ampkit.rl.policy import ActorCritic


class DeterministicPolicy(nn.Module):
    """``obs [B, obs_dim] -> action [B, action_dim]``: the normalised observation through the actor MLP."""

    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, policy: ActorCritic) -> None:
        """Freeze ``policy``'s normaliser (to float32 constants) and share its actor."""
        super().__init__()
        norm = policy.obs_norm
        self.register_buffer("mean", norm.mean.detach().to(torch.float32).clone())
        self.register_buffer("std", torch.sqrt(norm.var.detach() + norm.eps).to(torch.float32))
        self.clip = float(norm.clip)
        self.actor = policy.actor

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """``[B, obs_dim]`` raw observations -> ``[B, action_dim]`` mean actions."""
        return self.actor(torch.clamp((obs - self.mean) / self.std, -self.clip, self.clip))  # type: ignore[no-any-return]


def load_policy(run_dir: str | Path) -> tuple[ActorCritic, dict[str, Any]]:
    """The run's trained :class:`ActorCritic` (sizes from its config and checkpoint) and facts about it.

    Returns:
        ``(policy, info)`` with ``info`` holding ``env``, ``steps``, ``obs_dim`` and ``action_dim``.

    Raises:
        ConfigError: ``run_dir`` holds no checkpoint, or one without a policy.
    """
    from ampkit.train.rollout import load_run_policy

    cfg, policy, state = load_run_policy(run_dir)
    obs_dim, action_dim = int(policy.obs_norm.mean.shape[0]), int(policy.log_std.shape[0])
    info = {"env": cfg.env, "steps": int(state.get("steps", 0)), "obs_dim": obs_dim, "action_dim": action_dim}
    return policy, info


def export_onnx(run_dir: str | Path, path: str | Path, opset: int = 17) -> dict[str, Any]:
    """Write the run's deterministic policy to an ONNX file with a dynamic batch axis.

    The graph's input is ``obs`` and its output ``action``; the file's metadata records the
    environment, training steps and sizes. Returns that metadata.
    """
    import onnx

    policy, info = load_policy(run_dir)
    module = DeterministicPolicy(policy).eval()
    path = Path(path)
    if path.suffix != ".onnx":
        raise ConfigError(f"{path}: the output must end in .onnx")
    path.parent.mkdir(parents=True, exist_ok=True)
    example = torch.zeros(1, info["obs_dim"])
    # The TorchScript-based exporter (dynamo=False) needs no onnxscript; its deprecation notice is silenced.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            module,
            (example,),
            str(path),
            input_names=["obs"],
            output_names=["action"],
            dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}},
            opset_version=opset,
            dynamo=False,
        )
    model = onnx.load(str(path))
    for k, v in info.items():
        model.metadata_props.add(key=k, value=str(v))
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return info


def onnx_opsets() -> tuple[int, int]:
    """The ONNX opsets that torch's TorchScript exporter writes: ``(lowest, highest)``."""
    try:
        from torch.onnx import _constants

        return int(_constants.ONNX_MIN_OPSET), int(_constants.ONNX_TORCHSCRIPT_EXPORTER_MAX_OPSET)
    except (ImportError, AttributeError):  # a torch that moved them: torch's own error then says what is wrong
        return 1, 10**6


def export(
    run_dir: Annotated[Path, tyro.conf.Positional],
    output: Annotated[Path, tyro.conf.arg(aliases=["-o"])] = Path("policy.onnx"),
    opset: int = 17,
) -> int:
    """Export a trained run's deterministic policy, observation normaliser included, to ONNX.

    Args:
        run_dir: a directory written by `ampkit train`.
        output: the .onnx file to write (input "obs" [batch, obs_dim], output "action" [batch, action_dim]).
        opset: ONNX opset version.
    """
    from ampkit.motion.commands import check_output

    low, high = onnx_opsets()
    if not low <= opset <= high:
        raise ConfigError(f"--opset {opset}: torch {torch.__version__} exports ONNX opsets {low} to {high}")
    check_output(output, "-o/--output")
    info = export_onnx(run_dir, output, opset)
    print(f"wrote {output}: obs [batch, {info['obs_dim']}] -> action [batch, {info['action_dim']}] ({info['env']})")
    return 0
