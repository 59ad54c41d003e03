"""The sweep's trials as Ray Tune trials (``ampkit sweep style-weight --backend ray``).

Each trial is a function trainable that calls :func:`ampkit.train.sweep.run_trial` (the local loop's
own function) in the trial's absolute directory and reports its row. Each trial asks for all of this
machine's CPUs, so on one machine they run one at a time (ampkit's trainer uses the cores itself);
on a cluster (``RAY_ADDRESS``) as many run at once as there are nodes that size. Tune's own files go
to ``out/ray``. Ray is imported only here, only for ``--backend ray``.
"""

from __future__ import annotations

import os
import signal
import time
from typing import Any

from ampkit.errors import ConfigError, MotionDataError, NonFiniteError
from ampkit.train.sweep import SweepStopped, TrialSpec, run_trial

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
            ray.init(num_cpus=os.cpu_count() or 1, include_dashboard=False, log_to_driver=progress)
    except (ConnectionError, RuntimeError, ValueError) as e:
        where = f"the cluster at RAY_ADDRESS={address}" if address else "a local Ray instance"
        fix = "start its head with `ray start --head` or unset RAY_ADDRESS" if address else INSTALL_HINT
        raise ConfigError(f"--backend ray: could not reach {where} ({e}); {fix}") from None
    return True


def ray_trial(config: dict[str, Any], specs: dict[str, TrialSpec]) -> None:
    """Tune's function trainable: run the trial named ``config["trial"]`` and report its row once."""
    from ray import tune

    spec = specs[config["trial"]]
    notes: list[str] = []

    def say(line: str) -> None:
        print(line)
        notes.append(line)

    row = run_trial(spec, progress=False, say=say)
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
        cpus = os.cpu_count() or 1
        concurrent = None if os.environ.get("RAY_ADDRESS") else 1  # a cluster: as many as its CPUs hold
        tuner = tune.Tuner(
            tune.with_resources(tune.with_parameters(ray_trial, specs=by_name), {"cpu": cpus}),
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
        for line in res.metrics.get("notes", []):
            print(f"{name}: {line}")
        rows[name] = res.metrics["row"]
    return [rows[sp.run_dir.name] for sp in specs]
