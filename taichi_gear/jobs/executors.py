"""Who runs the tiles of a batch: this process, or the workers of a Dask cluster.

An executor takes tasks ``(key, function, args)`` and yields ``(key, result)`` as tasks
finish, in any order. The functions are plain module-level functions of taichi_gear (so a
worker process can import them); each worker process starts Taichi once, on its first
task, and keeps it. Only the client (the process that iterates) writes files.

Dask is optional (``pip install taichi_gear[dask]``) and imported only when asked for.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from taichi_gear.errors import UserError


class ExecutorError(RuntimeError, UserError):
    """The distributed engine cannot be started or reached; the message says why."""


class LocalExecutor:
    """Run every task here, one after the other."""

    description = "this process"
    #: The key of the task running now (None between tasks).
    running = None

    def run(self, tasks: Iterable[tuple]) -> Iterator[tuple]:
        for key, function, args in tasks:
            self.running = key
            result = function(*args)
            self.running = None
            yield key, result

    def close(self) -> None:
        pass


class DaskExecutor:
    """Run tasks on a Dask distributed cluster: ``workers`` local worker processes
    (a LocalCluster) or an existing scheduler at ``address`` (``tcp://host:port``)."""

    def __init__(self, workers: int | None = None, address: str | None = None):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ExecutorError("Dask is not installed: ./bootstrap dask (or pip install "
                                "'taichi_gear[dask]')") from None
        self.cluster = None
        try:
            if address is not None:
                self.client = Client(address, timeout="10s")
                self.description = f"the Dask scheduler at {address}"
            else:
                self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                            processes=True, dashboard_address=None)
                self.client = Client(self.cluster)
                self.description = f"{workers} local Dask worker processes"
        except (OSError, ValueError, TypeError) as err:
            raise ExecutorError(f"cannot reach the Dask scheduler {address!r}: {err}") from None

    def run(self, tasks: Iterable[tuple]) -> Iterator[tuple]:
        from dask.distributed import as_completed

        futures = {}
        for key, function, args in tasks:
            future = self.client.submit(function, *args, pure=False)
            futures[future] = key
        for future in as_completed(futures):
            yield futures[future], future.result()

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()
