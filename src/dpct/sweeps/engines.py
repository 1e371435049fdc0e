"""Where a sweep's points run: a local process pool that survives a crashed worker, or Dask."""

from __future__ import annotations

import contextlib
import signal
from collections import deque
from collections.abc import Callable

from dpct.errors import (
    InvalidInput,
)
from dpct.sweeps.point import Payload, error_row, load_payload, one_line, run_point
from dpct.sweeps.spec import SweepSpec

#: How many tasks per worker the local pool holds at once (a crash affects only these).
_IN_FLIGHT = 2

# -------------------------------------------------------------------- engines


_WORKER_PAYLOAD: Payload | None = None


def _init_worker(payload: Payload) -> None:
    """Pool initializer: load the sweep; leave Ctrl-C to the parent, which stops the pool."""
    global _WORKER_PAYLOAD
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER_PAYLOAD = payload
    with contextlib.suppress(Exception):  # a failure shows in the first task
        load_payload(payload)


def _pool_task(index: int) -> dict:
    if _WORKER_PAYLOAD is None:
        raise RuntimeError("the sweep's worker process was not initialised")
    return run_point(_WORKER_PAYLOAD, index)


def _pool_context():
    import multiprocessing

    # forkserver: workers fork from a clean server that has imported dpct once, without the
    # parent's threads (a progress bar, a Dask client); spawn where there is no fork.
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["dpct.sweeps.engines"])
        return context
    return multiprocessing.get_context("spawn")


def run_pool(
    spec: SweepSpec,
    simulate: bool,
    pending: list[int],
    workers: int,
    record: Callable[[dict], None],
) -> str:
    """Plan the points on a local process pool.

    At most ``_IN_FLIGHT`` tasks per worker are queued at once. A task that raises (a worker
    that cannot load the sweep, say) gives its point an ``error`` row, and the pool goes on.
    If a worker dies (a crash in native code, the kernel's OOM killer), the pool is broken:
    it is shut down, its workers gone, and the points whose rows were lost are rerun one at
    a time in a new pool; one that kills its worker alone is recorded as an error.
    """
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    payload = Payload.of(spec, simulate)
    queue, suspects = deque(pending), deque[int]()
    context = _pool_context()

    def finish(future, index: int) -> bool:
        """Record the row of a done task; False if its pool broke before it gave one."""
        try:
            row = future.result()
        except BrokenProcessPool:
            return False
        except Exception as e:  # raised by the task itself, not a crash
            message = f"internal error: the worker failed: {type(e).__name__}: {e}"
            row = error_row(spec, simulate, index, message)
        record(row)
        return True

    while queue or suspects:
        pool = ProcessPoolExecutor(workers, context, _init_worker, (payload,))
        in_flight: dict = {}  # future -> (point, whether it runs alone)
        try:
            while queue or suspects or in_flight:
                if suspects:  # alone in the pool, so that a crash names its point
                    if not in_flight:
                        future = pool.submit(_pool_task, suspects[0])
                        in_flight[future] = (suspects.popleft(), True)
                else:
                    while queue and len(in_flight) < _IN_FLIGHT * workers:
                        future = pool.submit(_pool_task, queue[0])
                        in_flight[future] = (queue.popleft(), False)
                done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                for future in done:  # only these: others may finish while this loop runs
                    if not finish(future, in_flight[future][0]):
                        raise BrokenProcessPool("a worker died")
                    del in_flight[future]
        except BrokenProcessPool:
            # A broken pool ends all its tasks; those that gave their row before keep it.
            wait(in_flight, timeout=60)
            for future, (index, alone) in in_flight.items():
                if future.done() and finish(future, index):
                    continue
                if alone:
                    message = "internal error: the worker process died planning this point"
                    record(error_row(spec, simulate, index, message))
                else:
                    suspects.append(index)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True, cancel_futures=True)  # no old worker outlives its pool
    return f"a local pool of {workers} worker processes"


def connect(scheduler):
    """A ``distributed.Client`` for a scheduler address or client, and whether it is ours."""
    from distributed import Client
    from distributed.comm import parse_address
    from distributed.comm.registry import get_backend

    if isinstance(scheduler, Client):
        return scheduler, False
    fix = "start it (dask scheduler), or check the address (e.g. tcp://10.0.0.5:8786)"
    try:  # a bad scheme, before a Client is half made (it would linger on exit)
        get_backend(parse_address(str(scheduler))[0])
    except (ValueError, TypeError) as e:
        raise InvalidInput(
            f"not a Dask scheduler address: {one_line(str(e))}", str(scheduler), fix
        ) from e
    try:
        return Client(scheduler, timeout="20s", set_as_default=False), True
    except (OSError, TimeoutError, ValueError, TypeError) as e:
        raise InvalidInput(
            f"cannot connect to the Dask scheduler: {one_line(str(e))}", str(scheduler), fix
        ) from e


def run_dask(
    spec: SweepSpec, simulate: bool, pending: list[int], client, record: Callable[[dict], None]
) -> str:
    """Plan the points on a Dask distributed cluster; the sweep is scattered once."""
    from distributed import as_completed

    futures = []
    try:
        data = client.scatter(Payload.of(spec, simulate), broadcast=True)
        futures = [client.submit(run_point, data, index, pure=False) for index in pending]
        index_of = {future.key: index for future, index in zip(futures, pending, strict=True)}
        for future in as_completed(futures, loop=client.loop):
            index = index_of[future.key]
            try:
                row = future.result()
            except Exception as e:  # KilledWorker, a lost connection, a worker's RuntimeError
                message = f"internal error: the Dask task failed: {type(e).__name__}: {e}"
                row = error_row(spec, simulate, index, message)
            record(row)
            future.release()
    except BaseException:
        with contextlib.suppress(Exception):
            client.cancel(futures)
        raise
    return f"the Dask cluster at {client.scheduler.address}"
