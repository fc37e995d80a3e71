"""The executors of ``train`` and ``predict``: this process, a local process pool, or a Dask cluster.

A light module (no numpy, no scipy): ``predict`` imports it to make its pool without importing the
trainer (scipy.optimize alone costs a ``predict`` process ~0.3 s).
"""

from __future__ import annotations

import os
from concurrent.futures import Executor, ProcessPoolExecutor


class SerialExecutor(Executor):
    """An executor that runs tasks in this process (workers=1, and the tests)."""

    def submit(self, fn, /, *args, **kwargs):
        from concurrent.futures import Future

        f: Future = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future
            f.set_exception(exc)
        return f


class ClusterExecutor(Executor):
    """A Dask distributed cluster as a ``concurrent.futures`` executor; closes its client at shutdown.

    The client's own executor (``Client.get_executor``) does not close the client, so it would
    stay connected after training; this one owns the client for the executor's lifetime.
    """

    def __init__(self, scheduler: str) -> None:
        from distributed import Client

        self.client = Client(scheduler, set_as_default=False)
        # pure=False: every task runs (no hashing of the frame arrays into task keys)
        self._executor = self.client.get_executor(pure=False)

    def submit(self, fn, /, *args, **kwargs):
        return self._executor.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        try:
            self._executor.shutdown(wait=wait and not cancel_futures)
        finally:
            self.client.close()


def make_executor(workers: int | None = None, scheduler: str | None = None) -> Executor:
    """A local process pool (``workers``, default all cores), in-process for 1, or a Dask cluster.

    ``scheduler`` is a Dask distributed scheduler address (``tcp://host:8786``); the tasks go
    to its workers through a ``concurrent.futures``-compatible executor (optional extra:
    ``distributed``; the workers need cpt_predictor installed and the map/track paths readable).
    """
    if scheduler:
        try:
            import distributed  # noqa: F401
        except ImportError as exc:
            raise RuntimeError("a scheduler address needs the optional extra 'distributed' "
                               "(pip install distributed)") from exc
        return ClusterExecutor(scheduler)
    n = workers or os.cpu_count() or 1
    return SerialExecutor() if n <= 1 else ProcessPoolExecutor(max_workers=n)
