"""Several trainer processes on torch.distributed: who is who, their seeds, and the collectives the trainer uses.

``torchrun --nproc-per-node K -m ampkit train ...`` (or ``ampkit train --nproc K``) starts K
ranks. Each rank owns ``num_envs`` environments (seeded from its global rank), its share of the
rollout, its replay buffers and reference bank. The actor-critic's and every discriminator's
gradients are averaged over the ranks (:meth:`TorchSync.mean_grads`: one flat all-reduce per
step, what DDP's buckets do), and normaliser statistics are merged from sums over the ranks, so
every rank holds the same networks. Rank 0 alone logs, evaluates and writes checkpoints; a
checkpoint gathers every rank's own state (:data:`LOCAL_KEYS`).

The backend is gloo on CPU and nccl on CUDA (gloo where several ranks share one GPU). Multi-node
runs go through torchrun's rendezvous (see README); all ranks read the checkpoint from the same
path on resume, so the run directory must be on a shared filesystem there.
"""

from __future__ import annotations

import datetime
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NoReturn

import torch
import torch.distributed as dist
from torch import nn

from ampkit.errors import ConfigError

#: How long a rank waits in a collective for the others (an evaluation on rank 0 takes tens of seconds).
TIMEOUT = datetime.timedelta(minutes=10)

#: Checkpoint entries that each rank owns; the rest (networks, optimisers, counters) are the same on every rank.
LOCAL_KEYS = ("obs", "ep_return", "ep_length", "gen", "torch_rng", "metric_gen", "disc_gen", "act_gen", "env",
              "reference_bank", "replays")  # fmt: skip


@dataclass(frozen=True)
class Ranks:
    """This process's place among the trainer processes."""

    rank: int = 0
    """Global rank, 0 to ``world - 1``."""
    world: int = 1
    """Number of trainer processes."""

    @property
    def main(self) -> bool:
        """Rank 0: the one that logs, evaluates and writes."""
        return self.rank == 0


def rank_seed(seed: int, rank: int) -> int:
    """The seed of rank ``rank``'s environments and random draws: ``seed`` on rank 0, distinct on every other."""
    return seed if rank == 0 else (seed + 1_000_003 * rank) % 2**63


def check_one_process(cfg: Any, world: int) -> None:
    """ConfigError if ``world > 1`` ranks would run ``cfg``'s thread overlaps (their collectives would interleave)."""
    for name in ("overlap_updates", "overlap_rollout", "overlap_discriminator"):
        if getattr(cfg, name) and world > 1:
            raise ConfigError(f"{name}: one process only (its threads would interleave the ranks' "
                              "collectives); leave it False with torchrun")  # fmt: skip


def env_ranks() -> Ranks:
    """The ranks torchrun describes in ``RANK`` / ``WORLD_SIZE`` (one process when they are unset)."""
    try:
        rank, world = int(os.environ.get("RANK", "0")), int(os.environ.get("WORLD_SIZE", "1"))
    except ValueError as e:
        raise ConfigError(f"RANK / WORLD_SIZE: not whole numbers ({e}); start several ranks with torchrun") from None
    if world < 1 or not 0 <= rank < world:
        raise ConfigError(f"RANK={rank}, WORLD_SIZE={world}: need 0 <= RANK < WORLD_SIZE")
    return Ranks(rank, world)


def backend_for(device: str, local_world: int, gpus: int) -> str:
    """``nccl`` for CUDA ranks with a GPU each, else ``gloo``.

    ``local_world`` is the ranks on this machine (torchrun's ``LOCAL_WORLD_SIZE``; the whole world counted
    against one machine's GPUs sent every multi-node run to gloo). Several ranks on one GPU, which NCCL
    refuses, take gloo: fewer GPUs than local ranks, or ``cuda:N`` (one index for every rank).
    """
    return "nccl" if device == "cuda" and gpus >= local_world else "gloo"


def local_world() -> int:
    """The ranks on this machine (torchrun's ``LOCAL_WORLD_SIZE``; ``WORLD_SIZE`` where it is unset)."""
    value = os.environ.get("LOCAL_WORLD_SIZE") or os.environ.get("WORLD_SIZE", "1")
    try:
        return int(value)
    except ValueError:
        raise ConfigError(f"LOCAL_WORLD_SIZE={value!r}: not a whole number; start ranks with torchrun") from None


def local_rank() -> int:
    """This process's index on its machine (torchrun's ``LOCAL_RANK``; 0 for one process)."""
    try:
        return int(os.environ.get("LOCAL_RANK", "0") or 0)
    except ValueError:
        value = os.environ["LOCAL_RANK"]
        raise ConfigError(f"LOCAL_RANK={value!r}: not a whole number; start ranks with torchrun") from None


def learner_device(name: str, local_rank: int = 0) -> torch.device:
    """The torch device of ``TrainConfig.device``: ``cpu``, ``cuda`` (GPU ``local_rank`` modulo the GPUs) or ``cuda:N``.

    Raises:
        ConfigError: a CUDA device is asked for where torch sees none, or ``cuda:N`` names a missing GPU.
    """
    if name == "cpu":
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise ConfigError(f"device={name!r}: torch {torch.__version__} sees no CUDA GPU here "
                          "(torch.cuda.is_available() is False); train with device=cpu")  # fmt: skip
    count = torch.cuda.device_count()
    index = local_rank % count if name == "cuda" else int(name.split(":", 1)[1])
    if index >= count:
        raise ConfigError(f"device={name!r}: this machine has {count} GPU(s) (cuda:0 to cuda:{count - 1})")
    return torch.device("cuda", index)


def init(device: str = "cpu") -> Ranks:
    """Join the process group torchrun set up (nothing for one process); returns this rank."""
    ranks = env_ranks()
    if ranks.world > 1 and not dist.is_initialized():
        gpus = torch.cuda.device_count() if device.startswith("cuda") else 0
        backend = backend_for(device, local_world(), gpus)
        if backend == "nccl":  # NCCL's object broadcasts and gathers go through the current GPU: this rank's
            dev = learner_device(device, local_rank())
            torch.cuda.set_device(dev)
            dist.init_process_group(backend, timeout=TIMEOUT, device_id=dev)
        else:
            dist.init_process_group(backend, timeout=TIMEOUT)
    return ranks


def shutdown() -> None:
    """Leave the process group after a run that every rank finished: all ranks meet once, then destroy it.

    Without it, gloo's worker threads outlive the interpreter and a rank can abort at exit
    (SIGABRT, "terminate called without an active exception") after training succeeded. Not for
    a run that failed: the other ranks may be inside a collective and would wait for this one.
    """
    if dist.is_initialized():
        dist.barrier()
        dist.destroy_process_group()


def exit_rank(code: int = 0) -> NoReturn:
    """End a rank's process now, once its run has finished and :func:`shutdown` returned: flush, then ``os._exit``.

    Interpreter teardown is where a rank that succeeded can still abort (SIGABRT, "terminate called
    without an active exception"): gloo's C++ threads and objects die with the interpreter's static
    state (pytorch/pytorch#179291 describes one such path). Seen here as a rare failure of a finished
    two-rank run under load. Every file a run writes is closed before this is called.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


class TorchSync:
    """:class:`ampkit.nn.Sync` over the default torch.distributed process group."""

    def __init__(self, world: int, device: torch.device | None = None) -> None:
        """Collectives among ``world`` ranks.

        ``device``: where they run (a rank's GPU for nccl); None: where each tensor already is.
        """
        self.world = world
        self.device = device

    def sum(self, t: torch.Tensor) -> torch.Tensor:
        """``t`` summed over the ranks (a new tensor, on ``t``'s device)."""
        out = t.detach().clone() if self.device is None else t.detach().to(self.device, copy=True)
        dist.all_reduce(out, op=dist.ReduceOp.SUM)
        return out.to(t.device)

    def mean_grads(self, params: Sequence[nn.Parameter]) -> None:
        """Average every parameter's gradient over the ranks in one flat all-reduce (missing ones count as zeros)."""
        grads = [p.grad if p.grad is not None else torch.zeros_like(p) for p in params]
        flat = torch.cat([g.reshape(-1) for g in grads])
        dist.all_reduce(flat, op=dist.ReduceOp.SUM)
        flat /= self.world
        i = 0
        for p in params:
            n = p.numel()
            p.grad = flat[i : i + n].view_as(p).clone()
            i += n

    def broadcast_module(self, module: nn.Module) -> None:
        """Copy rank 0's parameters and buffers into every rank's ``module``."""
        for t in list(module.parameters()) + list(module.buffers()):
            dist.broadcast(t.data, src=0)

    def any(self, flag: bool) -> bool:
        """Whether ``flag`` is true on any rank."""
        return bool(self.sum(torch.tensor([float(flag)]))[0] > 0)

    def gather(self, obj: Any, ranks: Ranks) -> list[Any] | None:
        """Every rank's ``obj`` on rank 0 (in rank order); None on the others."""
        out: list[Any] | None = [None] * self.world if ranks.main else None
        dist.gather_object(obj, out, dst=0)
        return out

    def broadcast(self, obj: Any) -> Any:
        """Rank 0's ``obj`` on every rank."""
        box = [obj]
        dist.broadcast_object_list(box, src=0)
        return box[0]


def split_state(state: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(shared, local)`` parts of a trainer state: the local ones are :data:`LOCAL_KEYS` and the prior's replays."""
    shared = {k: v for k, v in state.items() if k not in LOCAL_KEYS}
    local = {k: v for k, v in state.items() if k in LOCAL_KEYS}
    if "prior" in shared:
        prior = dict(shared["prior"])
        local["replays"] = prior.pop("replays")
        shared["prior"] = prior
    return shared, local


def join_state(shared: dict[str, Any], local: dict[str, Any]) -> dict[str, Any]:
    """Inverse of :func:`split_state`: one rank's whole trainer state."""
    state = {**shared, **{k: v for k, v in local.items() if k != "replays"}}
    if "replays" in local:
        state["prior"] = {**shared["prior"], "replays": local["replays"]}
    return state


def rank_state(state: dict[str, Any], ranks: Ranks, where: str) -> dict[str, Any]:
    """Rank ``ranks.rank``'s trainer state from a checkpoint ``state`` (one written by a run of as many ranks)."""
    saved = len(state["ranks"]) if "ranks" in state else 1
    if saved != ranks.world:
        raise ConfigError(
            f"{where}: written by a run of {saved} rank(s); resume it with as many (torchrun --nproc-per-node {saved})"
        )
    if "ranks" not in state:
        return state
    shared = {k: v for k, v in state.items() if k != "ranks"}
    return join_state(shared, state["ranks"][ranks.rank])
