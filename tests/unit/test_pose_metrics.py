import numpy as np
import pytest
import scipy.linalg
import scipy.spatial
import torch
from scipy.spatial.transform import Rotation

from ampkit.eval.pose_metrics import accel_error, jitter, mpjpe, pa_mpjpe, procrustes_align


def _scipy_pa_mpjpe(pred: np.ndarray, gt: np.ndarray) -> float:
    """Reference: per frame, rotation from scipy.linalg.orthogonal_procrustes, then the optimal scale."""
    errs = []
    for p, g in zip(pred.reshape(-1, *pred.shape[-2:]), gt.reshape(-1, *gt.shape[-2:]), strict=True):
        pc, gc = p - p.mean(0), g - g.mean(0)
        r, sv_sum = scipy.linalg.orthogonal_procrustes(pc, gc)  # minimises ||pc @ r - gc||
        assert np.linalg.det(r) > 0  # random test data is never reflection-optimal
        s = sv_sum / np.square(pc).sum()
        errs.append(np.linalg.norm(s * pc @ r - gc, axis=-1).mean())
    return float(np.mean(errs))


def test_mpjpe_hand_value():
    gt = np.zeros((1, 2, 3))  # T=1, J=2
    pred = np.array([[[3.0, 4.0, 0.0], [0.0, 0.0, 1.0]]])[None]  # distances 5 and 1
    assert mpjpe(pred, gt[None]) == pytest.approx(3.0)


def test_accel_error_hand_value():
    # One joint, T=3. gt at rest; pred x = (0, 1, 0): d2 = 0 - 2 + 0 = -2 -> error 2.
    gt = np.zeros((3, 1, 3))
    pred = np.zeros((3, 1, 3))
    pred[1, 0, 0] = 1.0
    assert accel_error(pred, gt) == pytest.approx(2.0)
    # Constant velocity motion has zero second difference: same error against a moving gt.
    gt2 = np.zeros((3, 1, 3))
    gt2[:, 0, 1] = [0.0, 0.5, 1.0]
    assert accel_error(pred + gt2, gt2) == pytest.approx(2.0)
    # T=4, pred y = (0, 0, 3, 0) -> d2 = (3, -6), gt 0 -> mean(3, 6) = 4.5.
    p = np.zeros((4, 1, 3))
    p[2, 0, 1] = 3.0
    assert accel_error(p, np.zeros_like(p)) == pytest.approx(4.5)


def test_jitter_hand_value():
    # x = t^3 has third difference 6 everywhere; a quadratic has 0.
    t = np.arange(6.0)
    x = np.zeros((6, 2, 3))
    x[:, 0, 2] = t**3
    x[:, 1, 0] = 2 * t**2
    assert jitter(x) == pytest.approx(3.0)  # mean(6, 0)


def test_pa_mpjpe_removes_similarity_and_matches_scipy():
    rng = np.random.default_rng(0)
    gt = rng.normal(size=(2, 5, 15, 3))
    rots = Rotation.random(10, random_state=1).as_matrix().reshape(2, 5, 3, 3)
    moved = 2.5 * np.einsum("btij,btkj->btki", rots, gt) + rng.normal(size=(2, 5, 1, 3))
    assert pa_mpjpe(moved, gt) == pytest.approx(0.0, abs=1e-9)
    assert mpjpe(moved, gt) > 1.0
    noisy = moved + 0.3 * rng.normal(size=moved.shape)
    ours = pa_mpjpe(noisy, gt)
    assert ours == pytest.approx(_scipy_pa_mpjpe(noisy, gt), rel=1e-9)
    assert 0.05 < ours < mpjpe(noisy, gt)


def test_procrustes_residual_matches_scipy_spatial_disparity():
    # scipy.spatial.procrustes standardises both sets and reports the residual sum of squares.
    rng = np.random.default_rng(3)
    gt = rng.normal(size=(15, 3))
    pred = 0.7 * gt @ Rotation.random(random_state=4).as_matrix().T + 0.2 * rng.normal(size=(15, 3)) + 1.0
    aligned = procrustes_align(torch.as_tensor(pred), torch.as_tensor(gt)).numpy()
    gc = gt - gt.mean(0)
    ours = np.square(aligned - gt).sum() / np.square(gc).sum()
    _, _, disparity = scipy.spatial.procrustes(gt, pred)
    assert ours == pytest.approx(disparity, rel=1e-9)


def test_pa_mpjpe_picks_a_rotation_not_a_reflection():
    rng = np.random.default_rng(5)
    gt = rng.normal(size=(1, 8, 3))
    mirrored = gt * np.array([-1.0, 1.0, 1.0])
    # A reflection could align perfectly; a proper rotation cannot.
    assert pa_mpjpe(mirrored, gt) > 0.1


def test_tensor_in_tensor_out_and_differentiable():
    gt = torch.randn(2, 4, 15, 3, dtype=torch.float64)
    pred = (gt + 0.1 * torch.randn_like(gt)).requires_grad_()
    for fn in (mpjpe, pa_mpjpe, accel_error):
        v = fn(pred, gt)
        assert isinstance(v, torch.Tensor) and v.dim() == 0
        (g,) = torch.autograd.grad(v, pred)
        assert torch.isfinite(g).all() and g.abs().sum() > 0
    assert isinstance(jitter(gt), torch.Tensor)
    assert float(mpjpe(pred.detach(), gt)) == pytest.approx(mpjpe(pred.detach().numpy(), gt.numpy()))


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="shape"):
        mpjpe(np.zeros((4, 15, 2)), np.zeros((4, 15, 2)))
    with pytest.raises(ValueError, match="differ"):
        mpjpe(np.zeros((4, 15, 3)), np.zeros((4, 14, 3)))
    with pytest.raises(ValueError, match="frames"):
        jitter(np.zeros((3, 15, 3)))


def test_reexported_from_eval_metrics():
    import ampkit.eval.metrics as metrics
    import ampkit.eval.pose_metrics as pm

    assert (metrics.mpjpe, metrics.pa_mpjpe, metrics.accel_error, metrics.jitter) == (
        pm.mpjpe,
        pm.pa_mpjpe,
        pm.accel_error,
        pm.jitter,
    )


def test_pa_mpjpe_where_the_best_rotation_needs_the_reflection_fix():
    """A mirrored pose: the unconstrained best orthogonal map is a reflection, the best rotation is not its SVD.

    Reference: the squared-error optimum over proper rotations, scale and translation found by a generic
    optimiser from many starts (scipy), its mean per-joint error reported as pa_mpjpe reports it.
    """
    from scipy.optimize import minimize

    rng = np.random.default_rng(3)
    gt = rng.normal(size=(8, 3)) * [1.0, 0.6, 0.3]
    pred = gt * [-1.0, 1.0, 1.0] + 0.05 * rng.normal(size=(8, 3))  # mirrored in x, plus noise
    pc, gc = pred - pred.mean(0), gt - gt.mean(0)
    r, _ = scipy.linalg.orthogonal_procrustes(pc, gc)
    assert np.linalg.det(r) < 0  # the case the reflection fix exists for

    def sq(x: np.ndarray) -> float:
        return float(np.square(np.exp(x[3]) * pc @ Rotation.from_rotvec(x[:3]).as_matrix().T - gc).sum())

    best = min((minimize(sq, np.concatenate([rng.normal(size=3) * 2, [0.0]]), method="BFGS") for _ in range(40)),
               key=lambda res: res.fun)  # fmt: skip
    aligned = np.exp(best.x[3]) * pc @ Rotation.from_rotvec(best.x[:3]).as_matrix().T
    want = float(np.linalg.norm(aligned - gc, axis=-1).mean())
    assert pa_mpjpe(pred[None], gt[None]) == pytest.approx(want, rel=1e-5)
