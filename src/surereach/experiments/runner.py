"""Run an experiment's runs on Dask distributed, writing each finished run to the store.

By default a LocalCluster on 127.0.0.1 with one single-threaded worker process per
core; `scheduler="tcp://host:port"` uses an existing cluster (`dask scheduler` /
`dask worker`, or dask-jobqueue on SLURM). Runs already in the store are skipped;
a worker that dies mid-run is replaced and its run retried by Dask; a killed driver
loses only the runs in flight.
"""

from __future__ import annotations

import logging
import os
from typing import Callable

from ..errors import SurereachError
from ..validation import check_int
from .config import RunSpec, config_hash
from .store import ResultStore
from .tasks import run_task

__all__ = ["run_experiment", "pending", "dask_client"]


def pending(experiment, store: ResultStore) -> list[RunSpec]:
    """Register the experiment's configurations and return the runs not stored yet."""
    store.rekey(config_hash)
    specs = experiment.tasks()
    todo = []
    done_by_hash: dict[str, set[int]] = {}
    for spec in specs:
        h = spec.config_hash
        if h not in done_by_hash:
            store.register(spec.experiment, h, experiment.to_dict(), spec.config)
            done_by_hash[h] = store.done(spec.experiment, h)
        if spec.seed not in done_by_hash[h]:
            todo.append(spec)
    return todo


def dask_client(workers: int | None, scheduler: str | None, timeout: float):
    """(client, cluster): a client of the scheduler at `scheduler` (cluster None), or of a new
    LocalCluster on 127.0.0.1 with `workers` single-threaded worker processes (default: one
    per core). A scheduler that cannot be reached is a SurereachError."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=f"{timeout}s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise SurereachError(f"cannot reach the Dask scheduler at {scheduler} ({exc}); start one with "
                                 "`dask scheduler` and `dask worker ADDRESS`, or omit --scheduler") from exc
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run_experiment(experiment, db, workers: int | None = None, scheduler: str | None = None,
                   progress: bool | Callable[[int, int], None] = True, serial: bool = False,
                   timeout: float = 10.0) -> int:
    """Run every run of `experiment` that `db` does not hold yet; returns how many ran.

    serial=True runs them one after another in this process, without Dask (for
    debugging and for comparison with a distributed run). timeout: seconds to wait for
    the scheduler at `scheduler`.
    """
    if workers is not None:
        workers = check_int("workers", workers, 1)
    client = cluster = None
    if scheduler and not serial:
        client, cluster = dask_client(workers, scheduler, timeout)  # before the store: a bad address writes nothing
    try:
        store = ResultStore(db)
    except BaseException:
        if client is not None:
            client.close()
        raise
    try:
        todo = pending(experiment, store)
        total = len(todo)
        bar = None
        if progress is True and total:
            from tqdm.auto import tqdm
            bar = tqdm(total=total, unit="run", desc=f"{experiment.name} runs")

        def finished(spec: RunSpec, result: dict, k: int) -> None:
            store.insert(spec.experiment, spec.config_hash, spec.seed, result)
            if bar is not None:
                bar.update(1)
            elif callable(progress):
                progress(k, total)

        try:
            if serial or not total:
                for k, spec in enumerate(todo, 1):
                    finished(spec, run_task(spec.to_dict()), k)
                return total
            from distributed import as_completed

            if client is None:
                client, cluster = dask_client(workers, scheduler, timeout)
            try:
                futures = {client.submit(run_task, spec.to_dict(), key=spec.key, pure=False, retries=3): spec
                           for spec in todo}
                for k, fut in enumerate(as_completed(futures), 1):
                    finished(futures[fut], fut.result(), k)
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()
            return total
        finally:
            if bar is not None:
                bar.close()
    finally:
        store.close()
        if client is not None and client.status != "closed":
            client.close()
