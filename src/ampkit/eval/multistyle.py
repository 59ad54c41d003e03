"""Multi-style evaluation: per commanded style, how close the motion is to each style's reference.

The verdict comes from discriminator-free measures only: the Fréchet style distance to every
style's reference, and a classifier trained on the reference clips alone
(:mod:`ampkit.eval.style_classifier`), whose row-normalised confusion matrix says which style
an independent judge recognises under each command.
"""

from __future__ import annotations

from typing import Any

import torch

from ampkit.eval.metrics import style_distance
from ampkit.eval.style_classifier import confusion_matrix, fit_style_classifier


def multi_style_metrics(policy: Any, env: Any, steps: int = 100, reference_windows: int = 2000) -> dict[str, Any]:
    """Roll the deterministic policy out under each style command in turn.

    Args:
        policy: an actor-critic with ``act(obs, deterministic=True)``.
        env: a multi-style environment (``force_style``, ``num_styles``,
            ``sample_reference_amp_obs_styles``, optionally ``style_names``; the toy or the
            character one); its command is left free again afterwards.
        steps: control steps per commanded style.
        reference_windows: reference windows per style, for the classifier and the distances.

    Returns:
        ``style_names`` (``[S]``, the env's names or the indices), ``style_confusion``
        (``[S][S]`` fractions, rows commanded, columns recognised), ``style_distance_matrix``
        (``[S][S]``: distance of command ``i``'s motion to style ``j``'s reference; ``None``
        for data-free ``j``), and ``style_accuracy`` (mean of the confusion diagonal over
        styles with data).
    """
    refs: dict[int, torch.Tensor] = env.sample_reference_amp_obs_styles(reference_windows)
    clf = fit_style_classifier(refs) if len(refs) >= 2 else None
    commanded, recognised, dist = [], [], []
    for s in range(env.num_styles):
        env.force_style(s)
        obs = env.reset()
        windows = []
        for _ in range(steps):
            with torch.no_grad():
                actions, _, _ = policy.act(obs, deterministic=True)
            obs, _, _, extras = env.step(actions)
            windows.append(extras["amp_obs"])
        w = torch.cat(windows)
        dist.append([style_distance(w, refs[j]) if j in refs else None for j in range(env.num_styles)])
        if clf is not None:
            commanded.append(torch.full((w.shape[0],), s))
            recognised.append(clf.predict(w))
    env.force_style(None)
    names = getattr(env, "style_names", None)
    out: dict[str, Any] = {"style_names": list(names) if names else [str(s) for s in range(env.num_styles)]}
    out["style_distance_matrix"] = dist
    if clf is not None:
        m = confusion_matrix(torch.cat(commanded), torch.cat(recognised), env.num_styles)
        out["style_confusion"] = m.tolist()
        out["style_accuracy"] = float(torch.stack([m[s, s] for s in refs]).mean())
    return out
