import numpy as np
import pytest
import scipy.linalg
import torch

from ampkit.eval.metrics import STD_FLOOR, frechet_distance, gaussian_fit, style_distance, style_distance_by_group


def _scipy_frechet(mu1, c1, mu2, c2):
    covmean = scipy.linalg.sqrtm(c1 @ c2).real
    return float(((mu1 - mu2) ** 2).sum() + np.trace(c1 + c2 - 2 * covmean))


def test_frechet_matches_scipy_sqrtm():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(5, 5)), rng.normal(size=(5, 5))
    c1, c2 = a @ a.T + 0.1 * np.eye(5), b @ b.T + 0.1 * np.eye(5)
    mu1, mu2 = rng.normal(size=5), rng.normal(size=5)
    got = frechet_distance(*(torch.tensor(x) for x in (mu1, c1, mu2, c2))).item()
    assert got == pytest.approx(_scipy_frechet(mu1, c1, mu2, c2), rel=1e-8)


def test_frechet_closed_forms():
    eye = torch.eye(3, dtype=torch.float64)
    z = torch.zeros(3, dtype=torch.float64)
    assert frechet_distance(z, eye, z, eye).item() == pytest.approx(0.0, abs=1e-12)
    # means only: squared distance
    assert frechet_distance(z, eye, torch.tensor([1.0, 2.0, 2.0]), eye).item() == pytest.approx(9.0)
    # isotropic scales: d (s1 - s2)^2 for standard deviations s1, s2
    assert frechet_distance(z, 4 * eye, z, 9 * eye).item() == pytest.approx(3 * (2 - 3) ** 2)


def test_gaussian_fit_and_style_distance():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(20000, 2, generator=g) * torch.tensor([1.0, 3.0]) + torch.tensor([5.0, -1.0])
    mu, cov = gaussian_fit(x)
    assert torch.allclose(mu, torch.tensor([5.0, -1.0], dtype=torch.float64), atol=0.06)
    assert torch.allclose(cov, torch.diag(torch.tensor([1.0, 9.0], dtype=torch.float64)), atol=0.2)
    y = torch.randn(20000, 2, generator=g) * torch.tensor([1.0, 3.0]) + torch.tensor([5.0, -1.0])
    assert style_distance(x, y) < 0.01
    # shifting a copy of the reference changes only the mean term: exactly shift^2 / std^2 when standardised
    sx = float(x[:, 0].std())
    assert style_distance(x + torch.tensor([1.0, 0.0]), x) == pytest.approx(1.0 / sx**2, rel=1e-6)
    assert style_distance(x + torch.tensor([1.0, 0.0]), x, standardize=False) == pytest.approx(1.0, rel=1e-6)
    # unstandardised, a shift of 3 in the second feature counts 9; standardised it counts about 1
    assert style_distance(x + torch.tensor([0.0, 3.0]), x, standardize=False) == pytest.approx(9.0, rel=1e-6)
    assert style_distance(x + torch.tensor([0.0, 3.0]), x) == pytest.approx(1.0, abs=0.02)
    # a doubled spread: standardised, (2 - 1)^2 per feature = 2 in all
    assert style_distance(2 * (x - x.mean(0)) + x.mean(0), x) == pytest.approx(2.0, rel=1e-3)


def test_style_distance_by_group_and_the_floor_on_a_barely_varying_feature():
    g = torch.Generator().manual_seed(1)
    ref = torch.randn(4000, 3, generator=g, dtype=torch.float64) * torch.tensor([0.001, 1.0, 2.0], dtype=torch.float64)
    moved = ref + torch.tensor([0.01, 0.0, 1.0], dtype=torch.float64)  # 1 cm on a feature of spread 1 mm
    s0, s2 = float(ref[:, 0].std()), float(ref[:, 2].std())
    groups = {"tiny": torch.tensor([0]), "rest": torch.tensor([1, 2])}
    # a shifted copy changes only the mean term: shift^2 / std^2 per feature
    d = style_distance_by_group(moved, ref, groups)
    assert d == pytest.approx({"tiny": 0.01**2 / s0**2, "rest": 1.0 / s2**2}, rel=1e-9)
    assert d["tiny"] == pytest.approx(100.0, rel=0.05)  # the 1 mm spread makes 1 cm count 100
    assert style_distance(moved, ref) == pytest.approx(d["tiny"] + d["rest"], rel=1e-9)
    # floored at 0.05 (in the feature's units) the same centimetre counts (0.01 / 0.05)^2 = 0.04
    f = style_distance_by_group(moved, ref, groups, floor=STD_FLOOR)
    assert f == pytest.approx({"tiny": 0.04, "rest": 1.0 / s2**2}, rel=1e-9)
    # statistics from other windows: the scale is theirs
    wide = ref * 2.0
    w = style_distance_by_group(moved, ref, groups, scale_from=wide)
    assert w == pytest.approx({"tiny": 0.01**2 / (2 * s0) ** 2, "rest": 1.0 / (2 * s2) ** 2}, rel=1e-9)
