"""The discriminator's update beside other work: the next rollout (``overlap_discriminator``) or PPO's update.

A discriminator step does not depend on the next rollout, so the update on rollout ``k``'s windows is
deferred: it runs in a second thread while rollout ``k + 1`` simulates, on whatever core time the rollout
leaves (its env and policy work runs on one thread; but MuJoCo's pool and OpenMP spin while they wait, so
on 2 cores little is left: 1.03-1.04x, benchmarks/RESULTS.md 2026-12-24),
and rollout ``k + 1``'s style rewards come from the discriminator it leaves (trained through rollout
``k``: one iteration older than in the default order, as where rewards are computed during the
rollout). The policy stays on-policy.

A checkpoint needs no pending work: :meth:`DeferredDiscUpdate.flush` runs a deferred update at once,
with the same arguments and the same thread count as it would have had beside the rollout, so a
resumed run continues bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from ampkit.train.collector import Background


def beside(update: Callable[[], dict[str, float]], work: Callable[[], dict[str, float]]) -> dict[str, float]:
    """``update()`` in a second thread while this thread runs ``work()`` (``overlap_updates``); both statistics."""
    job = Background(update, "ampkit-discriminator")
    try:
        out = work()
    finally:
        other = job.join()
    return {**out, **other}


class DeferredDiscUpdate:
    """Holds at most one deferred update; the statistics of a flushed one are handed out once."""

    def __init__(self, update: Callable[[torch.Tensor, torch.Tensor], dict[str, float]]) -> None:
        """``update(windows [M, D], style_ids [M])``: one discriminator iteration on those policy windows."""
        self._update = update
        self._windows: tuple[torch.Tensor, torch.Tensor] | None = None
        self.ready: dict[str, float] = {}
        """Statistics of an update that :meth:`flush` ran and that neither :meth:`beside` nor :meth:`take` returned."""

    @property
    def pending(self) -> bool:
        """Whether an update waits to run (deferred and neither run beside other work nor flushed)."""
        return self._windows is not None

    def defer(self, windows: torch.Tensor, style_ids: torch.Tensor) -> None:
        """Keep copies of ``windows [M, D]`` and the styles they were made under ``style_ids [M]``.

        Both buffers are rewritten by the next rollout while the update runs beside it (until 2026-12-25
        the ids were read from the live buffer then, so a multi-style update paired rollout k's windows
        with rollout k + 1's commands).
        """
        if self._windows is not None:
            raise RuntimeError("a deferred discriminator update is already waiting; run it (beside) or flush it first")
        self._windows = (windows.detach().clone(), style_ids.detach().clone())

    def take(self) -> dict[str, float]:
        """The statistics of a flushed update not yet handed out, else ``{}``."""
        out, self.ready = self.ready, {}
        return out

    def beside(self, work: Callable[[], dict[str, float]]) -> dict[str, float]:
        """The waiting update (if any) in a second thread while this thread runs ``work()``: all statistics."""
        done = self.take()
        if self._windows is None:
            return {**work(), **done}
        (windows, ids), self._windows = self._windows, None
        return {**done, **beside(lambda: self._update(windows, ids), work)}

    def flush(self) -> None:
        """Run a waiting update now, in this thread (a checkpoint, the end of training)."""
        if self._windows is not None:
            (windows, ids), self._windows = self._windows, None
            self.ready.update(self._update(windows, ids))
