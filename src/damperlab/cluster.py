# SPDX-License-Identifier: Apache-2.0
"""Where parallel model runs go: a Dask cluster, or this process.

One ``scheduler`` argument, shared by every command that runs many
independent simulations (``calibrate``, ``validate``, ``sweep``):

* ``None``: a :class:`dask.distributed.LocalCluster` of worker processes
  (one thread each; the core is single-threaded, so processes scale), with
  the workers' profiler off (:data:`PROFILER`);
* an address (``tcp://host:8786``): that scheduler's workers;
* a :class:`dask.distributed.Client`: that client (not closed here);
* ``"serial"`` (or ``"none"``, ``"local-thread"``): no Dask, every run in
  this process, in order.

Dask is imported only when a cluster is asked for.
"""

from __future__ import annotations

import os

SERIAL_NAMES = ("serial", "none", "local-thread")
#: The workers' statistical profiler, off in the LocalCluster started here: it samples
#: every thread's stack every 10 ms, and on a loaded 2-core machine it made a table-1
#: dyno program on a worker take 0.33 s against 0.16 s in this process (0.13-0.21 s off).
PROFILER = "distributed.worker.profile.enabled"


def is_serial(scheduler) -> bool:
    """True for the names that mean "no Dask, run in this process" (:data:`SERIAL_NAMES`)."""
    return isinstance(scheduler, str) and scheduler.strip().lower() in SERIAL_NAMES


class Cluster:
    """A Dask client for parallel runs, or none (serial); a context manager.

    Parameters
    ----------
    scheduler : None, str or dask.distributed.Client
        See the module docstring.
    n_workers : int, optional
        Worker processes of the LocalCluster started for ``scheduler=None``
        (default: the machine's cores, ``os.cpu_count()``).

    Attributes
    ----------
    client : dask.distributed.Client or None
        None when serial.
    description : str
        What runs the tasks, for reports (``"dask LocalCluster (2 worker processes)"``).
    n_workers : int
        Workers the scheduler has (1 when serial).
    """

    def __init__(self, scheduler=None, n_workers: int | None = None):
        self.client = None
        self._own_client = False
        self._own_cluster = None
        self.description = "serial (in-process)"
        self.n_workers = 1
        if is_serial(scheduler):
            return
        from dask.distributed import Client

        if scheduler is None:
            import dask
            from dask.distributed import LocalCluster

            nw = int(n_workers or max(1, os.cpu_count() or 1))
            with dask.config.set({PROFILER: False}):  # the workers take the config they start with
                self._own_cluster = LocalCluster(
                    n_workers=nw,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    # no dashboard; the scheduler's HTTP routes on a free local port, not 8787 (which
                    # another cluster on the machine may hold: a warning on stderr each time)
                    scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                    silence_logs=40,
                )
            self.client = Client(self._own_cluster)
            self._own_client = True
            self.description = f"dask LocalCluster ({nw} worker processes)"
        elif isinstance(scheduler, str):
            self.client = Client(scheduler)
            self._own_client = True
            self.description = f"dask scheduler {scheduler}"
        else:  # an existing Client
            self.client = scheduler
            self.description = f"dask client {getattr(scheduler, 'scheduler', scheduler)}"
        self.n_workers = len(self.client.scheduler_info().get("workers", {})) or 1

    def close(self):
        """Close the client and the LocalCluster this object started (a given Client stays open)."""
        if self.client is not None and self._own_client:
            self.client.close()
        if self._own_cluster is not None:
            self._own_cluster.close()
            self._own_cluster = None
        self.client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


__all__ = ["PROFILER", "SERIAL_NAMES", "Cluster", "is_serial"]
