"""The Dask client of a command: a LocalCluster of worker processes, or an existing scheduler.

``--scheduler ADDRESS`` connects to any running Dask scheduler (``dask scheduler`` by hand,
dask-jobqueue, Kubernetes, Coiled, ...); without it a ``distributed.LocalCluster`` of ``workers``
processes (default: the machine's cores) with one thread each runs here and is closed on exit.
"""
from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator

WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                 "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}
"""Dask settings of the LocalCluster's workers: no statistical profiler (it samples the task's
thread every 10 ms), and glibc's own heap trimming instead of Dask's ``MALLOC_TRIM_THRESHOLD_=65536``,
which returns freed memory to the system so eagerly that the analysis's many temporary numpy
arrays cost page faults and about twice the CPU time (``bench/bench_fleet.py``). A cluster behind
``--scheduler`` has its own configuration (the same keys in its workers' configuration)."""
CONNECT_TIMEOUT = "10s"
"""How long to try to reach a ``--scheduler`` before giving up."""


def local_cluster(workers: int | None = None, **kwargs):
    """A ``distributed.LocalCluster`` of ``workers`` processes (default: the machine's cores), one
    thread each (one task at a time per worker), no dashboard, its logs at ERROR, the workers
    configured with :data:`WORKER_CONFIG`; ``kwargs`` go to LocalCluster."""
    import dask
    from distributed import LocalCluster

    kwargs.setdefault("silence_logs", logging.ERROR)
    workers = workers or os.cpu_count() or 1
    with dask.config.set(WORKER_CONFIG):  # the nannies hand the configuration of their creation to the workers
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, **kwargs)


@contextlib.contextmanager
def client_for(scheduler: str | None = None, workers: int | None = None) -> Iterator:
    """A ``distributed.Client`` of the scheduler at ``scheduler``, else of a new LocalCluster of
    ``workers`` processes; closed (with the LocalCluster) on exit. ConnectionError naming the
    address when the scheduler cannot be reached."""
    from distributed import Client

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            raise ConnectionError(f"--scheduler: cannot connect to {scheduler} ({' '.join(str(exc).split())})") from None
        with client:
            yield client
        return
    with local_cluster(workers) as cluster, Client(cluster) as client:
        yield client


def cores_of(client) -> int:
    """Threads (task slots) of the client's cluster."""
    return sum(client.nthreads().values())
