"""The pose-lifting experiment: does an adversarial motion prior make a 2D-to-3D lifter's motion smoother?

Three variants of one small temporal lifting model (:class:`TemporalLifter`) see noisy 2D
keypoints of held-out clips and predict camera-frame root-relative 3D joints:

- ``supervised``: MPJPE loss only;
- ``holistic``: plus a holistic GRU prior's generator loss (:class:`HolisticGRUPrior`);
- ``per_joint``: plus per-joint GRU priors (:class:`PerJointGRUPrior`) and the feature regulariser
  towards the frozen supervised model's encoder features.

All three start from one supervised pre-training and then train for the same number of
fine-tuning steps on the same supervised minibatches (drawn by equally seeded generators; the priors
draw their own windows from another), so they see the same supervised data for the same time. The priors learn
from *unpaired* 3D motion: windows of clips that the supervised set does not contain. Clips
are split three ways (supervised / prior / test), so the test motions are new to everything.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass, field

import torch
from torch import nn

from ampkit.errors import ConfigError
from ampkit.eval.pose_metrics import accel_error, jitter, mpjpe, pa_mpjpe
from ampkit.motion.library import MotionLibrary
from ampkit.structured.data import CameraNoise, joint_parents, lifting_set
from ampkit.structured.loss import AMPLoss, AMPLossConfig
from ampkit.structured.priors import HolisticGRUPrior, PerJointGRUPrior

VARIANTS = ("supervised", "holistic", "per_joint")


@dataclass(frozen=True)
class PoseDemoConfig:
    """Settings of the pose-lifting experiment."""

    supervised_clips: tuple[str, ...] = (
        "humanoid3d_run", "humanoid3d_jump", "humanoid3d_punch", "humanoid3d_dance_a",
        "humanoid3d_getup_faceup", "humanoid3d_cartwheel", "humanoid3d_crawl",
    )  # fmt: skip
    """Clips with paired 2D/3D windows for the supervised loss."""
    prior_clips: tuple[str, ...] = ("humanoid3d_spinkick", "humanoid3d_spin", "humanoid3d_backflip", "humanoid3d_roll")
    """Clips whose 3D motion (unpaired) trains the priors."""
    test_clips: tuple[str, ...] = (
        "humanoid3d_walk",
        "humanoid3d_kick",
        "humanoid3d_dance_b",
        "humanoid3d_getup_facedown",
    )
    """Held-out clips for the metrics."""
    frames: int = 16
    """Window length T."""
    fps: float = 30.0
    """Sampling rate of the windows."""
    camera: CameraNoise = field(default_factory=CameraNoise)
    """Virtual cameras and detector noise."""
    train_windows: int = 8192
    """Supervised windows (fixed pool, mirrored half the time)."""
    prior_windows: int = 8192
    """Unpaired 3D windows for the priors."""
    test_windows: int = 512
    """Held-out windows for the metrics."""
    batch: int = 64
    """Minibatch of windows (lifter and priors)."""
    width: int = 256
    """Lifter width."""
    pretrain_steps: int = 2000
    """Supervised steps shared by all variants."""
    finetune_steps: int = 800
    """Steps of each variant after pre-training."""
    prior_warmup_steps: int = 150
    """Prior-only steps (against the pre-trained lifter) before fine-tuning."""
    lr: float = 1e-3
    """Lifter Adam learning rate (halved for fine-tuning)."""
    prior_lr: float = 1e-3
    """Prior Adam learning rate."""
    adv_weight: float = 0.02
    """Weight of the generator loss next to the MPJPE loss (metres)."""
    feature_weight: float = 1.0
    """Weight of the feature regulariser (per-joint variant)."""
    gp_weight: float = 1.0
    """Gradient penalty weight of the priors."""
    gp_every: int = 4
    """Take the gradient penalty every this many prior steps, scaled by it (lazy regularisation)."""
    holistic_hidden: int = 128
    """Hidden size of the holistic GRU."""
    joint_hidden: int = 32
    """Hidden size of each per-joint GRU."""
    seed: int = 0
    """Seed of data, initialisation and minibatches."""

    def __post_init__(self) -> None:
        for name in (
            "frames",
            "gp_every",
            "train_windows",
            "prior_windows",
            "test_windows",
            "batch",
            "width",
            "pretrain_steps",
        ):
            if getattr(self, name) < (4 if name == "frames" else 1):
                raise ConfigError(f"PoseDemoConfig.{name} must be positive (frames >= 4), got {getattr(self, name)}")
        if self.finetune_steps < 0 or self.prior_warmup_steps < 0:
            raise ConfigError("PoseDemoConfig.finetune_steps and prior_warmup_steps must be >= 0")
        if min(self.adv_weight, self.feature_weight, self.gp_weight) < 0:
            raise ConfigError("PoseDemoConfig.adv_weight, feature_weight and gp_weight must be >= 0")
        overlap = (set(self.supervised_clips) | set(self.prior_clips)) & set(self.test_clips)
        if overlap or set(self.supervised_clips) & set(self.prior_clips):
            raise ConfigError("PoseDemoConfig: supervised_clips, prior_clips and test_clips must be disjoint")


class TemporalLifter(nn.Module):
    """Per-frame MLP encoder, one residual temporal convolution, linear head.

    ``[B, T, J, 2]`` keypoints -> ``([B, T, J, 3]`` joints, ``[B, T, width]`` encoder features).
    """

    def __init__(self, num_joints: int, width: int = 256, kernel: int = 3) -> None:
        """Build the lifter.

        Args:
            num_joints: J.
            width: hidden width.
            kernel: temporal kernel size (odd).
        """
        super().__init__()
        self.num_joints = num_joints
        self.encoder = nn.Sequential(nn.Linear(2 * num_joints, width), nn.ReLU(), nn.Linear(width, width), nn.ReLU())
        self.temporal = nn.Conv1d(width, width, kernel, padding=kernel // 2)
        self.head = nn.Linear(width, 3 * num_joints)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Lift keypoints ``[B, T, J, 2]``; returns ``(pred [B, T, J, 3], features [B, T, width])``."""
        b, t = x.shape[:2]
        f = self.encoder(x.reshape(b, t, -1))
        h = f + torch.relu(self.temporal(f.transpose(1, 2)).transpose(1, 2))
        return self.head(h).reshape(b, t, self.num_joints, 3), f


def evaluate(model: TemporalLifter, target: torch.Tensor, inputs: torch.Tensor) -> dict[str, float]:
    """Metrics (metres) of ``model`` on ``inputs [N, T, J, 2]`` against ``target [N, T, J, 3]``."""
    with torch.no_grad():
        pred, _ = model(inputs)
    return {
        "mpjpe": float(mpjpe(pred, target)),
        "pa_mpjpe": float(pa_mpjpe(pred, target)),
        "accel_error": float(accel_error(pred, target)),
        "jitter": float(jitter(pred)),
    }


def _batches(n: int, batch: int, g: torch.Generator) -> Callable[[], torch.Tensor]:
    return lambda: torch.randint(0, n, (batch,), generator=g)


def _train(
    cfg: PoseDemoConfig,
    model: TemporalLifter,
    data: tuple[torch.Tensor, torch.Tensor],
    steps: int,
    lr: float,
    g: torch.Generator,
    tick: Callable[[], None],
    amp: AMPLoss | None = None,
    real: torch.Tensor | None = None,
    reference: TemporalLifter | None = None,
    prior_step: tuple[torch.optim.Optimizer, torch.Generator] | None = None,
) -> None:
    """Adam on MPJPE (+ the prior's generator loss and, with ``reference``, the feature regulariser).

    ``g`` draws the supervised minibatches alone, so variants given equally seeded generators see the same
    ones. With ``amp``, each step first updates the prior (real windows, drawn by ``prior_step``'s generator, vs
    the lifter's detached output) with ``prior_step``'s optimiser (the warm-up's, its moments carried over).
    """
    target, inputs = data
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    d_opt, g_prior = prior_step if prior_step is not None else (None, None)
    pick = _batches(len(target), cfg.batch, g)
    for step in range(steps):
        idx = pick()
        pred, feats = model(inputs[idx])
        loss = (pred - target[idx]).norm(dim=-1).mean()
        if amp is not None and real is not None and d_opt is not None:
            lazy = float(cfg.gp_every) if step % cfg.gp_every == 0 else 0.0
            d_loss = amp.discriminator_loss(
                real[torch.randint(0, len(real), (cfg.batch,), generator=g_prior)], pred, lazy
            )
            d_opt.zero_grad()
            d_loss.backward()
            d_opt.step()
            loss = loss + cfg.adv_weight * amp.generator_loss(pred)
            if reference is not None:
                with torch.no_grad():
                    _, ref_feats = reference(inputs[idx])
                loss = loss + amp.feature_loss(feats, ref_feats)
        opt.zero_grad()
        loss.backward()
        opt.step()
        tick()


def _warm_prior(cfg: PoseDemoConfig, amp: AMPLoss, model: TemporalLifter, inputs: torch.Tensor,
                real: torch.Tensor, g: torch.Generator, d_opt: torch.optim.Optimizer,
                tick: Callable[[], None]) -> None:  # fmt: skip
    """Train the prior alone with ``d_opt``: real windows vs the (fixed) lifter's predictions, drawn by ``g``."""
    for step in range(cfg.prior_warmup_steps):
        with torch.no_grad():
            fake, _ = model(inputs[torch.randint(0, len(inputs), (cfg.batch,), generator=g)])
        lazy = float(cfg.gp_every) if step % cfg.gp_every == 0 else 0.0
        loss = amp.discriminator_loss(real[torch.randint(0, len(real), (cfg.batch,), generator=g)], fake, lazy)
        d_opt.zero_grad()
        loss.backward()
        d_opt.step()
        tick()


def run_pose_demo(cfg: PoseDemoConfig, progress: Callable[[str, int], Callable[[], None]] | None = None) -> dict:
    """Run the three variants; returns ``{variant: {mpjpe, pa_mpjpe, accel_error, jitter}}`` (metres) and traces.

    Args:
        cfg: the experiment's settings.
        progress: ``progress(stage, total_steps)`` returns a per-step callback (e.g. a rich bar).

    Returns:
        ``{"metrics": {variant: {...}}, "trace": {"gt": [T], variant: [T]}}``; the trace is one
        test window's left-wrist x coordinate, for the plot.
    """
    torch.manual_seed(cfg.seed)
    prog = progress or (lambda _stage, _n: lambda: None)
    libs = [MotionLibrary(list(c)) for c in (cfg.supervised_clips, cfg.prior_clips, cfg.test_clips)]
    parents = joint_parents(libs[0].skeleton.parents)
    nj = len(parents)
    train = lifting_set(libs[0], cfg.train_windows, cfg.frames, cfg.fps, cfg.camera, cfg.seed + 1)
    real, _ = lifting_set(libs[1], cfg.prior_windows, cfg.frames, cfg.fps, cfg.camera, cfg.seed + 2)
    test = lifting_set(libs[2], cfg.test_windows, cfg.frames, cfg.fps, cfg.camera, cfg.seed + 3, mirror=False)
    g = torch.Generator().manual_seed(cfg.seed + 4)

    base = TemporalLifter(nj, cfg.width)
    _train(cfg, base, train, cfg.pretrain_steps, cfg.lr, g, prog("pre-train (supervised)", cfg.pretrain_steps))
    base.requires_grad_(False)
    metrics: dict[str, dict[str, float]] = {}
    trace: dict[str, list[float]] = {"gt": test[0][0, :, 13, 0].tolist()}
    for variant in VARIANTS:
        model = copy.deepcopy(base).requires_grad_(True)
        amp, prior_opt = None, None
        g_batches = torch.Generator().manual_seed(cfg.seed + 5)  # the same supervised minibatches for each variant
        if variant != "supervised":
            per_joint = variant == "per_joint"
            acfg = AMPLossConfig(gp_weight=cfg.gp_weight, feature_weight=cfg.feature_weight if per_joint else 0.0)
            prior = (
                PerJointGRUPrior(nj, 12, cfg.joint_hidden)
                if per_joint
                else HolisticGRUPrior(nj, 12, cfg.holistic_hidden)
            )
            amp = AMPLoss(prior, nj, acfg, parents=parents)
            amp.fit_normaliser(real)
            g_prior = torch.Generator().manual_seed(cfg.seed + 6)
            d_opt = torch.optim.Adam(amp.parameters(), lr=cfg.prior_lr)
            _warm_prior(cfg, amp, model, train[1], real, g_prior, d_opt,
                        prog(f"{variant}: prior warm-up", cfg.prior_warmup_steps))  # fmt: skip
            prior_opt = (d_opt, g_prior)
        ref = base if variant == "per_joint" else None
        _train(cfg, model, train, cfg.finetune_steps, 0.5 * cfg.lr, g_batches, prog(variant, cfg.finetune_steps),
               amp, real, ref, prior_opt)  # fmt: skip
        metrics[variant] = evaluate(model, *test)
        with torch.no_grad():
            trace[variant] = model(test[1][:1])[0][0, :, 13, 0].tolist()
    return {"metrics": metrics, "trace": trace}
