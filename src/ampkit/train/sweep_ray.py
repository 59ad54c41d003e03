"""The sweep's trials as Ray Tune trials (``ampkit sweep style-weight --backend ray``).

Each trial is a function trainable that calls :func:`ampkit.train.sweep.run_trial` (the local loop's
own function) in the trial's absolute directory, from the driver's working directory (Tune moves a
worker into its trial's own; relative clip paths would break), and reports its row. Each trial asks for
all the CPUs of the largest node (of the GPU nodes, and a GPU, for ``--set device=cuda``), so on one
machine they run one at a time (ampkit's trainer uses the cores itself); on a cluster (``RAY_ADDRESS``)
one per node of that size (smaller nodes take none). Tune's
own files go to ``out/ray``. Ray is imported only here, only for ``--backend ray``.
"""

from __future__ import annotations

import os
import signal
import time
from typing import Any

from ampkit.errors import ConfigError, MotionDataError, NonFiniteError
from ampkit.train.sweep import SweepStopped, TrialSpec, run_trial, trial_config

INSTALL_HINT = "pip install 'ampkit[ray]' (Ray Tune), or use --backend local"


def import_tune() -> Any:
    """``(ray, ray.tune)``; ConfigError naming ``--backend ray`` and the fix if Ray Tune is not installed."""
    try:
        import ray
        from ray import tune
    except ImportError as e:
        raise ConfigError(f"--backend ray: Ray Tune cannot be imported ({e}); {INSTALL_HINT}") from None
    return ray, tune


def start_ray(ray: Any, progress: bool) -> bool:
    """Connect to the cluster at ``RAY_ADDRESS``, or start Ray on this machine; False if Ray was already up."""
    if ray.is_initialized():
        return False
    address = os.environ.get("RAY_ADDRESS")
    try:
        if address:
            ray.init(address=address, log_to_driver=progress)
        else:
            cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
            ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=progress)  # the cores this process may use
    except (ConnectionError, RuntimeError, ValueError) as e:
        where = f"the cluster at RAY_ADDRESS={address}" if address else "a local Ray instance"
        fix = "start its head with `ray start --head` or unset RAY_ADDRESS" if address else INSTALL_HINT
        raise ConfigError(f"--backend ray: could not reach {where} ({e}); {fix}") from None
    return True


def trial_resources(ray: Any, gpu: bool) -> dict[str, float]:
    """What one trial asks for: every CPU of the largest live node (of those with a GPU, and one GPU, where ``gpu``).

    ConfigError where a GPU is asked for and no live node has one.
    """
    nodes = [n.get("Resources", {}) for n in ray.nodes() if n.get("Alive")]
    if gpu:  # the largest node that has a GPU, so that one such node can take the request
        nodes = [r for r in nodes if r.get("GPU", 0.0) >= 1]
        if not nodes:
            raise ConfigError("--backend ray with --set device=cuda: no Ray node has a GPU; use device=cpu")
    need: dict[str, float] = {"cpu": max((r.get("CPU", 0.0) for r in nodes), default=1.0) or 1.0}
    return {**need, "gpu": 1.0} if gpu else need


def ray_trial(config: dict[str, Any], specs: dict[str, TrialSpec], cwd: str = "", progress: bool = False) -> None:
    """Tune's function trainable: run the trial named ``config["trial"]`` from ``cwd`` and report its row once.

    ``progress``: the trainer's progress lines (once a minute where the worker's output is not a terminal).
    """
    from ray import tune

    if cwd and os.path.isdir(cwd):
        os.chdir(cwd)
    spec = specs[config["trial"]]
    notes: list[str] = []

    def say(line: str) -> None:
        print(line)
        notes.append(line)

    row = run_trial(spec, progress=progress, say=say)
    shown: dict[str, Any] = {k: row[k] for k in ("style_distance", "task_return") if k in row}  # Tune's columns
    tune.report({**shown, "row": row, "notes": notes})


def _failure(name: str, error: BaseException, log_dir: str) -> Exception:
    """The trial's own ampkit error (as a ConfigError), or a RuntimeError pointing at its log."""
    cause = getattr(error, "cause", None) or error
    if isinstance(cause, SweepStopped):
        return cause
    if isinstance(cause, (ConfigError, MotionDataError, NonFiniteError)):
        return ConfigError(f"trial {name}: {cause}")
    return RuntimeError(f"trial {name} failed under Ray ({type(cause).__name__}: {cause}); its log: {log_dir}")


def run_trials_ray(specs: list[TrialSpec], progress: bool = True) -> list[dict[str, Any]]:
    """Run ``specs`` as Ray Tune trials (storage under the first trial's ``out/ray``); their rows, in order."""
    ray, tune = import_tune()
    by_name = {sp.run_dir.name: sp for sp in specs}
    storage = specs[0].run_dir.parent.absolute() / "ray"
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}  # ray.init installs its own
    started = start_ray(ray, progress)
    try:
        need = trial_resources(ray, any(trial_config(sp).device.startswith("cuda") for sp in specs))
        concurrent = None if os.environ.get("RAY_ADDRESS") else 1  # a cluster: as many as its nodes hold
        trainable = tune.with_parameters(ray_trial, specs=by_name, cwd=os.getcwd(), progress=progress)
        tuner = tune.Tuner(
            tune.with_resources(trainable, need),
            param_space={"trial": tune.grid_search(list(by_name))},
            tune_config=tune.TuneConfig(max_concurrent_trials=concurrent, reuse_actors=True),
            run_config=tune.RunConfig(
                name=time.strftime("sweep_%Y-%m-%d_%H-%M-%S"),
                storage_path=str(storage),
                verbose=1 if progress else 0,
                failure_config=tune.FailureConfig(max_failures=0),
            ),
        )
        results = tuner.fit()
    finally:
        if started:
            ray.shutdown()
        for sig, handler in handlers.items():  # ... and ray.shutdown leaves them: give the caller's back
            signal.signal(sig, handler)
    rows: dict[str, dict[str, Any]] = {}
    for res in results:
        name = res.config["trial"]
        if res.error is not None:
            raise _failure(name, res.error, res.path)
        if not res.metrics or "row" not in res.metrics:
            raise SweepStopped(f"trial {name} stopped before it finished; run the same sweep again to resume it")
        for line in res.metrics.get("notes", []) if not progress else ():  # with progress, the worker's own print
            print(f"{name}: {line}")
        rows[name] = res.metrics["row"]
    return [rows[sp.run_dir.name] for sp in specs]
