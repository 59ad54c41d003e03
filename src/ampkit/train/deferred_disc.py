"""The discriminator's update beside other work: the next rollout (``overlap_discriminator``) or PPO's update.

The rollout leaves core time idle (the environment's own Python work and the policy's passes run on
one core while the physics threads wait); a discriminator step is independent of it. So the update on
rollout ``k``'s windows is deferred: it runs in a second thread while rollout ``k + 1`` simulates,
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
    """Holds at most one deferred update; its statistics are handed out once, by :meth:`join`."""

    def __init__(self, update: Callable[[torch.Tensor], dict[str, float]]) -> None:
        """``update(windows [M, D])``: one discriminator iteration on those policy windows, its statistics."""
        self._update = update
        self._windows: torch.Tensor | None = None
        self._job: Background[dict[str, float]] | None = None
        self.ready: dict[str, float] = {}
        """Statistics of an update that finished (by :meth:`flush`) and that no :meth:`join` returned yet."""

    @property
    def pending(self) -> bool:
        """Whether an update waits to be started (deferred and neither started nor flushed)."""
        return self._windows is not None

    def defer(self, windows: torch.Tensor) -> None:
        """Keep a copy of ``windows [M, D]`` (the rollout storage is rewritten by the next rollout)."""
        if self._job is not None or self._windows is not None:
            raise RuntimeError("a deferred discriminator update is already waiting; join or flush it first")
        self._windows = windows.detach().clone()

    def start(self) -> None:
        """Run the deferred update (if any) in a background thread, beside whatever this thread does next."""
        if self._windows is None:
            return
        windows, self._windows = self._windows, None
        self._job = Background(lambda: self._update(windows), "ampkit-discriminator")

    def join(self) -> dict[str, float]:
        """Wait for a started update; its statistics (or those of a flushed one), else ``{}``."""
        out, self.ready = self.ready, {}
        if self._job is not None:
            job, self._job = self._job, None
            out = {**out, **job.join()}
        return out

    def beside(self, work: Callable[[], dict[str, float]]) -> dict[str, float]:
        """:meth:`start`, ``work()`` in this thread meanwhile, :meth:`join`: ``work``'s statistics and the update's."""
        self.start()
        try:
            out = work()
        finally:
            other = self.join()
        return {**out, **other}

    def flush(self) -> None:
        """Finish everything now: wait for a started update, run a waiting one in this thread."""
        self.ready = self.join()
        if self._windows is not None:
            windows, self._windows = self._windows, None
            self.ready.update(self._update(windows))
