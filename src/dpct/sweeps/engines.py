"""Where a sweep's points run: a local process pool that survives a crashed worker, or Dask."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from functools import partial
from typing import TypeVar

from dpct import interrupts
from dpct.errors import ClusterLost, DpctError, InvalidInput
from dpct.sweeps.point import Payload, error_row, load_payload, one_line, run_point
from dpct.sweeps.spec import SweepSpec

#: How many tasks per worker the local pool holds at once (a crash affects only these).
_IN_FLIGHT = 2

T = TypeVar("T")

# -------------------------------------------------------------------- engines


_WORKER_PAYLOAD: Payload | None = None
#: How long stopping a pool may wait for its workers and its thread [s].
_STOP_TIMEOUT = 10.0
#: How often a Dask sweep looks at its cluster [s], and how long it waits for a worker when
#: none is left before it gives up [s].
_POLL = 1.0
_NO_WORKER_TIMEOUT = 60.0
_LOST = "lost the Dask scheduler in the middle of the sweep"


def _init_worker(payload: Payload) -> None:
    """Pool initializer: load the sweep; leave signals to the parent, and die with it.

    Ctrl-C is the parent's to handle: it stops the pool. SIGTERM keeps its default action,
    which the pool uses to stop a broken pool's workers. A thread watches the parent: if
    it dies without stopping the pool (SIGKILL, the OOM killer), the worker exits, and with
    the last worker the forkserver and the resource tracker, whose pipes then close.
    """
    global _WORKER_PAYLOAD
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, interrupts.SIGNALS)  # see _start
    parent = multiprocessing.parent_process()
    if parent is not None and parent.sentinel is not None:
        threading.Thread(
            target=_exit_with, args=(parent.sentinel,), name="dpct-parent", daemon=True
        ).start()
    _WORKER_PAYLOAD = payload
    with contextlib.suppress(Exception):  # a failure shows in the first task
        load_payload(payload)


def _exit_with(sentinel: int) -> None:
    """End this worker when the parent process is gone (its sentinel pipe closes)."""
    from multiprocessing.connection import wait

    wait([sentinel])
    os._exit(1)


def _pool_task(index: int) -> dict:
    if _WORKER_PAYLOAD is None:
        raise RuntimeError("the sweep's worker process was not initialised")
    return run_point(_WORKER_PAYLOAD, index)


def _pool_context():
    # forkserver: workers fork from a clean server that has imported dpct once, without the
    # parent's threads (a progress bar, a Dask client); spawn where there is no fork.
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["dpct.sweeps.engines", "dpct.sweeps.preload"])
        return context
    return multiprocessing.get_context("spawn")


def _start(step: Callable[[], T]) -> T:
    """Start processes (the forkserver, a worker) with SIGINT and SIGTERM held.

    A signal then neither cuts a start in two, which leaves a child that prints a traceback
    as it finds its parent gone, nor reaches a child before it has set up its own handling:
    the children start with both blocked (the forkserver unblocks them in
    :mod:`dpct.sweeps.preload`, a worker in :func:`_init_worker`). The interrupt is raised
    once the start is done, and wins over an error that it caused.
    """
    with interrupts.deferred(block=True):
        return step()


def _start_forkserver() -> None:
    from multiprocessing import forkserver, resource_tracker

    resource_tracker.ensure_running()  # which unblocks both signals once it has started
    signal.pthread_sigmask(signal.SIG_BLOCK, interrupts.SIGNALS)
    forkserver.ensure_running()


def _stop(pool) -> None:
    """Stop a pool now: kill its workers, then join them and the pool's thread.

    The points they were planning are dropped (the table keeps the rows done). Killing them
    first, rather than letting them finish their tasks, makes this prompt, and leaves
    nothing for the interpreter's exit to wait on: concurrent.futures joins its pools'
    threads at exit, without a timeout, which is where a second Ctrl-C used to hang.
    """
    processes = list((getattr(pool, "_processes", None) or {}).values())
    thread = getattr(pool, "_executor_manager_thread", None)
    for process in processes:
        with contextlib.suppress(Exception):
            process.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + _STOP_TIMEOUT
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(max(0.0, deadline - time.monotonic()))
    if thread is not None:
        thread.join(max(0.0, deadline - time.monotonic()))


def run_pool(  # noqa: C901 - to split (issue 32): one long validation or loop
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

    An interrupt (SIGINT, SIGTERM) or any other exception stops the pool at once: its
    workers are killed and joined before it propagates, and further signals meanwhile are
    held, so that a second Ctrl-C neither interrupts the stop nor leaves a process behind.
    """
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    payload = Payload.of(spec, simulate)
    queue, suspects = deque(pending), deque[int]()
    context = _pool_context()
    if context.get_start_method() == "forkserver":
        _start(_start_forkserver)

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

    def serve(pool) -> None:
        """Run the queue on the pool; put the points of a pool that broke back in line."""
        in_flight: dict = {}  # future -> (point, whether it runs alone)
        try:
            while queue or suspects or in_flight:
                if suspects:  # alone in the pool, so that a crash names its point
                    if not in_flight:
                        future = _start(partial(pool.submit, _pool_task, suspects[0]))
                        in_flight[future] = (suspects.popleft(), True)
                else:
                    while queue and len(in_flight) < _IN_FLIGHT * workers:
                        future = _start(partial(pool.submit, _pool_task, queue[0]))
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

    while queue or suspects:
        pool = ProcessPoolExecutor(workers, context, _init_worker, (payload,))
        try:
            serve(pool)
            pool.shutdown(wait=True, cancel_futures=True)  # no old worker outlives its pool
        except BaseException:
            with interrupts.held():
                _stop(pool)
            raise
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


@contextlib.contextmanager
def quiet_dask() -> Iterator[None]:
    """Hide distributed's log while a client that lost its scheduler closes.

    Its reconnection, cancelled by the close, logs a long traceback that says no more than
    :class:`ClusterLost`.
    """
    import logging

    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] == "distributed"]
    loggers = [logging.getLogger(name) for name in ["distributed", *names]]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels, strict=True):
            logger.setLevel(level)


def _the_sweep(payload: Payload) -> Payload:
    """A task whose result is the sweep: lost with its worker, the scheduler remakes it."""
    return payload


def _check_cluster(client, address: str, idle: list[float]) -> None:
    """Raise ClusterLost if the client lost its scheduler, or no worker is left for long.

    ``idle`` holds when the cluster was first seen without a worker (empty while it has
    some); tasks wait for workers that come back until then.
    """
    if client.status not in ("running", "connecting"):
        raise ClusterLost(address, _LOST)
    try:
        workers = client.scheduler_info().get("workers") or {}
    except Exception:  # the client's view of the cluster is gone with its scheduler
        workers = {}
    if workers:
        idle.clear()
    elif not idle:
        idle.append(time.monotonic())
    elif time.monotonic() - idle[0] > _NO_WORKER_TIMEOUT:
        raise ClusterLost(
            address, f"the Dask cluster has had no worker for {_NO_WORKER_TIMEOUT:g} s"
        )


def run_dask(
    spec: SweepSpec, simulate: bool, pending: list[int], client, record: Callable[[dict], None]
) -> str:
    """Plan the points on a Dask distributed cluster; the sweep is sent once.

    The sweep goes to the cluster as a task's result, not as scattered data, so that the
    scheduler can make it again if the workers that held it die. The tasks of a worker that
    dies are rerun on the others, or on new ones: the scheduler does this, and gives up on a
    point only when it has killed three workers (``KilledWorker``, an ``error`` row). If the
    scheduler is lost, or no worker is left for ``_NO_WORKER_TIMEOUT`` seconds, the sweep
    raises :class:`ClusterLost`; the points not done have no row, so a rerun plans them.
    That includes any error of the client once it has lost its scheduler (a result being
    fetched, say), and its log meanwhile is hidden.
    """
    address = str(client.scheduler.address)
    futures: dict = {}
    try:
        with quiet_dask():  # a lost scheduler is ClusterLost: the client's log adds only noise
            _wait_dask(spec, simulate, pending, client, record, address, futures)
    except BaseException as e:
        with contextlib.suppress(Exception):
            client.cancel(list(futures))
        lost = client.status != "running"  # a result lost on its way, say, with the scheduler
        if lost and isinstance(e, Exception) and not isinstance(e, DpctError):
            raise ClusterLost(address, _LOST) from e
        raise
    return f"the Dask cluster at {address}"


def _wait_dask(spec, simulate, pending, client, record, address: str, futures: dict) -> None:
    """:func:`run_dask`'s tasks, submitted into ``futures`` and their rows recorded."""
    from concurrent.futures import CancelledError

    from distributed import wait as wait_for

    data = client.submit(_the_sweep, Payload.of(spec, simulate), pure=False)
    for index in pending:
        futures[client.submit(run_point, data, index, pure=False)] = index
    remaining, idle = set(futures), list[float]()
    while remaining:
        try:
            with client.as_current():
                done, remaining = wait_for(remaining, _POLL, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        except CancelledError as cancelled:  # all of them, when the scheduler is lost
            raise ClusterLost(address, _LOST) from cancelled
        for future in done:
            if future.status == "finished":
                row = future.result()
            elif future.status == "error":  # KilledWorker, or a worker's RuntimeError
                e = future.exception()
                message = f"internal error: the Dask task failed: {type(e).__name__}: {e}"
                row = error_row(spec, simulate, futures[future], message)
            else:  # cancelled: the client lost its scheduler
                raise ClusterLost(address, _LOST)
            record(row)
            future.release()
        _check_cluster(client, address, idle)
