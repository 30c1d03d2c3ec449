"""Where designs are evaluated: in this process, or on Dask workers (local or a cluster).

Both runners are pymoo elementwise runners (``runner(f, X) -> [out, ...]``) with two
additions the optimisation loop and the sweep need:

* ``begin(generation, replay, on_result)`` before a batch: ``replay`` maps an index of
  the batch to a stored record (a resumed run does not recompute those; the stored x must
  equal the asked one), and ``on_result(generation, index, x, out, replayed)`` is called
  as each evaluation completes -- in completion order -- so that it can be stored at once;
* robustness: on Dask a task whose worker died is rescheduled by the scheduler; if it
  still fails (``KilledWorker``, a lost connection) it is resubmitted, up to
  ``max_attempts`` times, and only then recorded as a failed design.  A sweep never
  loses a sample.

:func:`make_runner` picks one: ``workers=1`` (the default) evaluates in-process and needs
no set-up; ``workers=N`` starts a local Dask cluster of N single-threaded worker
processes; ``scheduler="tcp://host:port"`` uses an existing cluster.  The Dask path is
pymoo's :class:`~pymoo.parallelization.dask.DaskParallelization` with the bookkeeping
above.
"""
from __future__ import annotations

import contextlib
import logging
import os

import numpy as np
from pymoo.core.problem import LoopedElementwiseEvaluation
from pymoo.parallelization.dask import DaskParallelization

from warp_opt.errors import InputError

logger = logging.getLogger(__name__)


class _Bookkeeping:
    """Replay of stored evaluations and the per-evaluation callback (see the module docstring)."""

    generation = 0
    replay: dict = {}
    on_result = None

    def begin(self, generation: int, replay: dict | None = None, on_result=None) -> None:
        self.generation, self.replay, self.on_result = generation, dict(replay or {}), on_result

    def _replayed(self, index: int, x) -> dict | None:
        from warp_opt.optimize.problem import record_out
        record = self.replay.get(index)
        if record is None:
            return None
        if not np.array_equal(np.asarray(record["x"], dtype=float), np.asarray(x, dtype=float)):
            raise InputError(f"the stored evaluation {index} of generation {self.generation} is of another design "
                             f"than this run asks for: the run directory does not belong to this run")
        return record_out(record)

    def _done(self, index: int, x, out: dict, replayed: bool) -> None:
        if self.on_result is not None:
            self.on_result(self.generation, index, x, out, replayed)


class LocalRunner(_Bookkeeping, LoopedElementwiseEvaluation):
    """In-process, one design after the other."""

    workers = 1

    def __call__(self, f, X):
        outs = []
        for i, x in enumerate(X):
            out = self._replayed(i, x)
            replayed = out is not None
            if not replayed:
                out = f(x)
            self._done(i, x, out, replayed)
            outs.append(out)
        return outs


class DaskRunner(_Bookkeeping, DaskParallelization):
    """pymoo's DaskParallelization, results handled as they complete, lost tasks resubmitted."""

    def __init__(self, client, max_attempts: int = 5):
        super().__init__(client)
        self.max_attempts = max_attempts

    @property
    def workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {})) if self.client is not None else 0

    def __call__(self, f, X):
        from distributed import as_completed

        outs = [None] * len(X)
        todo = []
        for i, x in enumerate(X):
            out = self._replayed(i, x)
            if out is not None:
                outs[i] = out
                self._done(i, x, out, True)
            else:
                todo.append(i)
        # designs go in small chunks: one task per design cost ~20 % of the throughput on 2
        # local workers (scheduling latency against ~40 ms designs); about 4 chunks per
        # worker keep both busy to the end and bound what a killed worker takes with it
        size = max(1, min(16, len(todo) // (4 * max(self.workers, 1)) or 1))
        chunks = [todo[k:k + size] for k in range(0, len(todo), size)]
        pending = {}
        for chunk in chunks:
            # pure=False: a resubmitted chunk must get a new task, not the failed one back
            pending[self.client.submit(_evaluate_chunk, f, [X[i] for i in chunk], pure=False)] = (chunk, 1)
        queue = as_completed(list(pending))
        for future in queue:
            chunk, attempt = pending.pop(future)
            try:
                results = future.result()
            except Exception as e:  # noqa: BLE001 - KilledWorker, CommClosedError, a lost scheduler...
                if attempt < self.max_attempts:
                    again = self.client.submit(_evaluate_chunk, f, [X[i] for i in chunk], pure=False)
                    pending[again] = (chunk, attempt + 1)
                    queue.add(again)
                    continue
                results = [_failure_out(f, X[i], f"lost {attempt} times on the Dask workers "
                                                 f"({type(e).__name__}: {e})") for i in chunk]
            for i, out in zip(chunk, results):
                outs[i] = out
                self._done(i, X[i], out, False)
        return outs


def bookkeeping_runner(runner):
    """``runner`` if it reports each evaluation as it completes (one of the runners here), the
    equivalent runner here for pymoo's looped and Dask runners, else None (a runner that only
    returns whole batches)."""
    if hasattr(runner, "begin"):
        return runner
    if type(runner) is LoopedElementwiseEvaluation:
        return LocalRunner()
    if type(runner) is DaskParallelization:
        return DaskRunner(runner.client)
    return None


def _evaluate_chunk(f, xs) -> list:
    """On a worker: evaluate a few designs in order."""
    return [f(x) for x in xs]


def _failure_out(f, x, reason: str) -> dict:
    from warp_opt.optimize.problem import record_out
    problem = getattr(f, "problem", None)
    if problem is None or not hasattr(problem, "failure_record"):
        raise RuntimeError(reason)
    return record_out(problem.failure_record(x, reason))


@contextlib.contextmanager
def make_runner(workers: int = 1, scheduler: str | None = None):
    """Yield a runner: in-process (workers=1), a local Dask cluster (workers > 1), or the Dask
    cluster at ``scheduler``.  The cluster and the client are closed on exit."""
    if scheduler and workers not in (None, 1):
        raise InputError("give --workers or --scheduler, not both")
    if scheduler:
        from distributed import Client
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as e:
            raise InputError(f"cannot connect to the Dask scheduler at {scheduler}: {e}") from None
        logger.info("Dask: the cluster at %s, dashboard at %s", scheduler, client.dashboard_link)
        try:
            yield DaskRunner(client)
        finally:
            client.close()
        return
    workers = 1 if workers is None else int(workers)
    if workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    if workers == 1:
        yield LocalRunner()
        return
    from distributed import Client, LocalCluster
    # one task thread per worker process (processes sidestep the GIL and gmsh's global state),
    # and the cores shared out among the workers' numba sweeps: 2 workers with 2 sweep threads
    # each on 2 cores only contend (the sweep's result does not depend on its thread count)
    sweep_threads = max(1, (os.cpu_count() or 1) // workers)
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.ERROR,
                           env={"NUMBA_NUM_THREADS": str(sweep_threads), "OMP_NUM_THREADS": str(sweep_threads)})
    try:
        client = Client(cluster)
        logger.info("Dask: %d local workers, dashboard at %s", workers, client.dashboard_link)
        try:
            yield DaskRunner(client)
        finally:
            client.close()
    finally:
        cluster.close()
