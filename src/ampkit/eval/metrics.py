"""Evaluation metrics as pure functions of tensors (no networks, no environments)."""

from __future__ import annotations

import torch

from ampkit.eval.pose_metrics import accel_error, jitter, mpjpe, pa_mpjpe  # noqa: F401 (re-exported)
from ampkit.nn import mlp

STD_FLOOR = 0.05
"""Smallest feature spread (rad, m, m/s, rad/s) used to standardise character style distances.

Without it a feature the reference barely varies (the Laikago pace clip's root features reach 0.0005) turns
millimetres into dozens of standard deviations and dominates the distance."""


def gaussian_fit(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and (unbiased) covariance of samples: ``[B, D] -> ([D], [D, D])``, in float64."""
    x = x.detach().to(torch.float64).reshape(x.shape[0], -1)
    if x.shape[0] < 2:
        raise ValueError(f"gaussian_fit needs at least 2 samples, got {x.shape[0]}")
    mu = x.mean(dim=0)
    xc = x - mu
    return mu, xc.T @ xc / (x.shape[0] - 1)


def _sqrt_psd(c: torch.Tensor) -> torch.Tensor:
    """Symmetric square root of a PSD matrix by eigendecomposition (negative eigenvalues clamped)."""
    w, v = torch.linalg.eigh(0.5 * (c + c.T))
    return (v * w.clamp_min(0.0).sqrt()) @ v.T


def frechet_distance(mu1: torch.Tensor, cov1: torch.Tensor, mu2: torch.Tensor, cov2: torch.Tensor) -> torch.Tensor:
    """Squared Fréchet (2-Wasserstein) distance between two Gaussians.

    ``||mu1 - mu2||^2 + tr(C1 + C2 - 2 (C1^1/2 C2 C1^1/2)^1/2)``, which equals the FID formula
    ``tr(C1 + C2 - 2 (C1 C2)^1/2)``.

    Args:
        mu1: ``[D]`` mean of the first Gaussian.
        cov1: ``[D, D]`` its covariance.
        mu2: ``[D]`` mean of the second.
        cov2: ``[D, D]`` its covariance.

    Returns:
        ``[]`` non-negative distance (float64).
    """
    mu1, mu2, cov1, cov2 = (t.to(torch.float64) for t in (mu1, mu2, cov1, cov2))
    s1 = _sqrt_psd(cov1)
    cross = torch.linalg.eigvalsh(s1 @ cov2 @ s1).clamp_min(0.0).sqrt().sum()
    d = (mu1 - mu2).square().sum() + torch.trace(cov1) + torch.trace(cov2) - 2.0 * cross
    return d.clamp_min(0.0)


def standardizer(reference: torch.Tensor, min_std: float = 1e-4, floor: float = 0.0) -> tuple[torch.Tensor, ...]:
    """Per-feature ``(keep [D] bool, mean [D], std [D])`` from reference windows.

    Features whose reference standard deviation is below ``min_std`` are left out (``keep``
    False): the reference never varies them (a rigid neck, a structurally constant rotation
    component), so any motion there would count infinitely. This is the discriminator's
    constant-feature rule. The others' standard deviations are floored at ``floor``, in the
    features' own physical units (rad, m, m/s, rad/s), so that a feature the reference barely
    varies does not turn millimetres into dozens of standard deviations.

    Args:
        reference: ``[B, D]`` reference feature windows.
        min_std: reference spread below which a feature is left out.
        floor: smallest standard deviation used for the rest.
    """
    r = reference.detach().to(torch.float64).reshape(reference.shape[0], -1)
    mean, std = r.mean(dim=0), r.std(dim=0)
    return std >= min_std, mean, std.clamp_min(floor)


def style_distance(
    policy: torch.Tensor,
    reference: torch.Tensor,
    standardize: bool = True,
    min_std: float = 1e-4,
    floor: float = 0.0,
    scale_from: torch.Tensor | None = None,
) -> float:
    """Style-fidelity distance: Fréchet distance between Gaussian fits of policy and reference features.

    With ``standardize``, features the reference does not vary are left out and both sets are
    scaled per feature by the reference statistics (:func:`standardizer`), so the number has
    no units and every feature counts alike. Read it beside its noise floor
    (:func:`style_distance_floor`): with finite samples two draws of the reference itself are
    not at distance 0.

    Args:
        policy: ``[B_p, D]`` policy feature windows.
        reference: ``[B_r, D]`` reference feature windows.
        standardize: standardise by the reference statistics first.
        min_std: see :func:`standardizer`.
        floor: see :func:`standardizer`.
        scale_from: reference windows to take the statistics from (default ``reference``).

    Returns:
        The distance (0 for identical distributions).
    """
    p = policy.detach().to(torch.float64).reshape(policy.shape[0], -1)
    r = reference.detach().to(torch.float64).reshape(reference.shape[0], -1)
    if standardize:
        keep, mean, std = standardizer(r if scale_from is None else scale_from, min_std, floor)
        p, r = ((p - mean) / std)[:, keep], ((r - mean) / std)[:, keep]
    if p.shape[1] == 0:
        return 0.0
    return float(frechet_distance(*gaussian_fit(p), *gaussian_fit(r)))


def style_distance_by_group(
    policy: torch.Tensor,
    reference: torch.Tensor,
    groups: dict[str, torch.Tensor],
    floor: float = 0.0,
    scale_from: torch.Tensor | None = None,
) -> dict[str, float]:
    """:func:`style_distance` of each feature group alone: ``{group: distance}``.

    Args:
        policy: ``[B_p, D]`` policy feature windows.
        reference: ``[B_r, D]`` reference feature windows.
        groups: ``{group: [n] long indices into D}`` (:func:`ampkit.features.amp_feature_groups`).
        floor: see :func:`standardizer`.
        scale_from: ``[B_s, D]`` reference windows to take the statistics from (default ``reference``).
    """
    return {
        k: style_distance(policy[:, idx], reference[:, idx], floor=floor,
                          scale_from=None if scale_from is None else scale_from[:, idx])
        for k, idx in groups.items()
    }  # fmt: skip


def style_distance_floor(
    reference: torch.Tensor,
    n: int,
    generator: torch.Generator,
    min_std: float = 1e-4,
    floor: float = 0.0,
    repeats: int = 1,
) -> float:
    """The style distance between two random halves of reference windows: the distance's noise floor.

    ``reference`` is split at random (not first half against second, which differ in gait
    phase) into two sets of ``n`` windows, standardised by the statistics of the whole; with
    ``repeats`` the mean over that many random splits (one split of walk windows, ``n = 2400``,
    ranges over 0.16-0.78 from seed to seed).

    Args:
        reference: ``[>= 2n, D]`` reference windows drawn at random times.
        n: windows per half (use the number of policy windows, since the bias depends on it).
        generator: the split's generator.
        min_std: see :func:`standardizer`.
        floor: see :func:`standardizer`.
        repeats: random splits to average over.
    """
    if reference.shape[0] < 2 * n:
        raise ValueError(f"need at least {2 * n} reference windows for two halves of {n}, got {reference.shape[0]}")
    total = 0.0
    for _ in range(repeats):
        perm = torch.randperm(reference.shape[0], generator=generator)
        a, b = reference[perm[:n]], reference[perm[n : 2 * n]]
        total += style_distance(a, b, min_std=min_std, floor=floor, scale_from=reference)
    return total / repeats


def roc_auc(scores_pos: torch.Tensor, scores_neg: torch.Tensor) -> float:
    """Area under the ROC curve: the probability that a positive scores above a negative (ties count 1/2).

    Args:
        scores_pos: ``[n_p]`` scores of the positives.
        scores_neg: ``[n_n]`` scores of the negatives.
    """
    s = torch.cat((scores_pos, scores_neg)).to(torch.float64)
    order = torch.argsort(s)
    ranks = torch.empty_like(s)
    ranks[order] = torch.arange(1, s.numel() + 1, dtype=torch.float64)
    uniq, inv = torch.unique(s, return_inverse=True)  # average ranks over ties
    mean_rank = torch.zeros(uniq.numel(), dtype=torch.float64).index_add_(0, inv, ranks)
    mean_rank /= torch.bincount(inv, minlength=uniq.numel()).to(torch.float64)
    r = mean_rank[inv][: scores_pos.numel()].sum()
    n_p, n_n = scores_pos.numel(), scores_neg.numel()
    return float((r - n_p * (n_p + 1) / 2) / (n_p * n_n))


def classifier_auc(
    policy: torch.Tensor,
    reference: torch.Tensor,
    policy_groups: torch.Tensor | None = None,
    steps: int = 300,
    seed: int = 0,
    min_std: float = 1e-4,
    floor: float = 0.0,
) -> float:
    """Held-out AUC of a small classifier of policy windows against reference windows (0.5: indistinguishable).

    The classifier (an MLP [64, 64] trained by full-batch Adam on the logistic loss, classes
    weighted equally) is fitted on one half of each set and scored on the other. Policy windows
    from one episode are correlated, so with ``policy_groups`` (an episode id per window) whole
    episodes go to one side of the split.

    Args:
        policy: ``[B_p, D]`` policy windows.
        reference: ``[B_r, D]`` reference windows at random times.
        policy_groups: ``[B_p]`` group id per policy window, or None for a random split.
        steps: Adam steps.
        seed: split and initialisation seed.
        min_std: see :func:`standardizer`.
        floor: see :func:`standardizer`.
    """
    g = torch.Generator().manual_seed(seed)
    keep, mean, std = standardizer(reference, min_std, floor)

    def z(x: torch.Tensor) -> torch.Tensor:
        return ((x.detach().to(torch.float64).reshape(x.shape[0], -1) - mean) / std)[:, keep].float()

    p, r = z(policy), z(reference)
    if policy_groups is not None and int(torch.unique(policy_groups).numel()) >= 2:
        ids = torch.unique(policy_groups)
        train_ids = ids[torch.randperm(ids.numel(), generator=g)[: ids.numel() // 2]]
        p_train = torch.isin(policy_groups, train_ids)
    else:
        p_train = torch.zeros(p.shape[0], dtype=torch.bool)
        p_train[torch.randperm(p.shape[0], generator=g)[: p.shape[0] // 2]] = True
    r_train = torch.zeros(r.shape[0], dtype=torch.bool)
    r_train[torch.randperm(r.shape[0], generator=g)[: r.shape[0] // 2]] = True
    with torch.random.fork_rng(devices=[]):  # the seed sets this net only, not the caller's global generator
        torch.manual_seed(seed)
        net = mlp(p.shape[1], (64, 64), 1)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3, weight_decay=1e-4)
    x = torch.cat((p[p_train], r[r_train]))
    y = torch.cat((torch.ones(int(p_train.sum())), torch.zeros(int(r_train.sum()))))
    w = torch.where(y > 0, 0.5 / y.sum().clamp_min(1), 0.5 / (1 - y).sum().clamp_min(1))
    for _ in range(steps):
        loss = (torch.nn.functional.binary_cross_entropy_with_logits(net(x)[:, 0], y, reduction="none") * w).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        return roc_auc(net(p[~p_train])[:, 0], net(r[~r_train])[:, 0])
