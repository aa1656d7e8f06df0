"""Where the evaluation's jobs run: this process (serial) or a Dask cluster.

    runner = open_runner(store, libs, serial=False, workers=None, scheduler=None)

* serial: every job in this process, in order (the reference the parallel runs are compared to);
* default: a dask.distributed LocalCluster of `workers` single-threaded worker processes (every
  core when None);
* scheduler="tcp://host:8786" (or PLANT_SIM_SCHEDULER): an existing cluster, started with
  `dask scheduler` and `dask worker tcp://host:8786 --nthreads 1` on each machine from a checkout of
  the same commit after `make setup` (docs/evaluation.md).

Workers never read this machine's files: the fixed-point core libraries (built here, one per
parameter set and variant) travel to every worker as bytes in a worker plugin, which writes them
into the worker's own local directory under their SHA-256 and points plant_sim.control.fxcore
there; the plugin refuses a worker whose package differs from this one (code hash).

Either runner reads finished jobs back from the store and writes each new result the moment it
arrives, so a killed run loses only the jobs in flight.
"""
from __future__ import annotations

import hashlib
import logging
import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from dask.distributed import Client, LocalCluster, Worker, WorkerPlugin, as_completed

from plant_sim.control import fxcore
from . import store as S
from .progress import Progress

SCHEDULER_ENV = "PLANT_SIM_SCHEDULER"
PLUGIN_NAME = "plant_sim-fxcore"
# Work on the critical path (a bisection step, a PI refinement step) goes before queued batch jobs.
CHAIN_PRIORITY = 10


class WorkerCodeError(RuntimeError):
    """A worker's plant_sim differs from the client's (code hash named)."""


class FxCoreLibraries(WorkerPlugin):
    """Hands every worker the core libraries as bytes (no shared file system assumed)."""

    def __init__(self, libs: dict[str, bytes], code: str) -> None:
        self.libs, self.code = libs, code

    def setup(self, worker: Worker) -> None:
        mine = S.code_hash()
        if mine != self.code:
            raise WorkerCodeError(f"worker {worker.address}: plant_sim code hash {mine[:12]} differs from "
                                  f"the client's {self.code[:12]}: run the worker from the same commit")
        base = Path(worker.local_directory) / "fxcore"
        for variant, data in self.libs.items():
            path = base / hashlib.sha256(data).hexdigest() / "libfxcore.so"
            if not path.exists():
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(".tmp")
                tmp.write_bytes(data)
                os.replace(tmp, path)
            fxcore.use_library(variant, path)


class Runner:
    """Runs jobs (plant_sim.evaluation.store.Job, first argument the parameter set) through the
    store; subclasses compute."""

    def __init__(self, store: S.Store, quiet: bool = False) -> None:
        self.store, self.quiet = store, quiet
        self.counts: dict[str, dict[str, int]] = {}   # parameter set -> jobs loaded / computed
        self._lock = threading.Lock()

    def _count(self, job: S.Job, what: str) -> None:
        with self._lock:
            c = self.counts.setdefault(job.args[0], dict(loaded=0, computed=0))
            c[what] += 1

    @property
    def loaded(self) -> int:
        return sum(c["loaded"] for c in self.counts.values())

    @property
    def computed(self) -> int:
        return sum(c["computed"] for c in self.counts.values())

    def map(self, jobs: list[S.Job], label: str | None = None, priority: int = 0) -> list[Any]:
        """Results of `jobs` in their order; finished ones from the store, the rest computed and
        stored one by one as they finish."""
        results: list[Any] = [None] * len(jobs)
        todo = []
        for i, j in enumerate(jobs):
            if j.key in self.store:
                results[i] = self.store.get(j.key)
                self._count(j, "loaded")
            else:
                todo.append(i)
        prog = Progress(label or "", len(jobs), done=len(jobs) - len(todo), quiet=self.quiet or label is None)
        for k, r in self._compute([jobs[i] for i in todo], priority):
            self.store.put(jobs[todo[k]].key, r)
            results[todo[k]] = r
            self._count(jobs[todo[k]], "computed")
            prog.tick()
        prog.close()
        return results

    def run(self, job: S.Job) -> Any:
        """One job on the critical path (a bisection or refinement step)."""
        return self.map([job], priority=CHAIN_PRIORITY)[0]

    def concurrently(self, *thunks: Callable[[], Any]) -> list[Any]:
        """The thunks' results in their order (the callers mix sections of different types)."""
        raise NotImplementedError

    def _compute(self, jobs: list[S.Job], priority: int) -> Iterator[tuple[int, Any]]:
        """(index in jobs, result) of each job as it finishes."""
        raise NotImplementedError

    def close(self) -> None:
        pass

    def describe(self) -> str:
        raise NotImplementedError


class SerialRunner(Runner):
    def _compute(self, jobs: list[S.Job], priority: int) -> Iterator[tuple[int, Any]]:
        for k, j in enumerate(jobs):
            yield k, j.fn(*j.args)

    def concurrently(self, *thunks: Callable[[], Any]) -> list[Any]:
        return [t() for t in thunks]

    def describe(self) -> str:
        return "serial (this process)"


class DaskRunner(Runner):
    def __init__(self, store: S.Store, client: Client, cluster: LocalCluster | None, quiet: bool = False) -> None:
        super().__init__(store, quiet)
        self.client, self.cluster = client, cluster

    def _compute(self, jobs: list[S.Job], priority: int) -> Iterator[tuple[int, Any]]:
        futs = {self.client.submit(j.fn, *j.args, key=f"{j.fn.__name__}-{j.key}", pure=False,
                                   priority=priority): k for k, j in enumerate(jobs)}
        for fut in as_completed(futs):
            yield futs[fut], fut.result()
            fut.release()

    def concurrently(self, *thunks: Callable[[], Any]) -> list[Any]:
        with ThreadPoolExecutor(max_workers=len(thunks)) as ex:
            return [f.result() for f in [ex.submit(t) for t in thunks]]

    def describe(self) -> str:
        n = len(self.client.scheduler_info(n_workers=-1)["workers"])
        where = "LocalCluster" if self.cluster is not None else f"cluster {self.client.scheduler.address}"
        return f"Dask {where}, {n} workers, dashboard {self.client.dashboard_link}"

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def open_runner(store: S.Store, libs: dict[str, bytes], *, serial: bool = False, workers: int | None = None,
                scheduler: str | None = None, quiet: bool = False) -> Runner:
    """A serial runner, or a Dask client on `scheduler` / a new LocalCluster (module docstring),
    its workers handed `libs` (variant -> core library bytes)."""
    if serial:
        return SerialRunner(store, quiet)
    scheduler = scheduler or os.environ.get(SCHEDULER_ENV) or None
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, silence_logs=logging.WARNING)
        client = Client(cluster)
    client.register_plugin(FxCoreLibraries(libs, S.code_hash()), name=PLUGIN_NAME)
    return DaskRunner(store, client, cluster, quiet)
