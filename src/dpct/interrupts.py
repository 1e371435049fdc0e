"""Interrupts: SIGINT and SIGTERM end a command cleanly, even where a library hides them.

While :func:`handled` is active, SIGINT raises :class:`KeyboardInterrupt` and SIGTERM raises
:class:`Terminated` (a subclass, so that every clean-up an interrupt runs also runs for
SIGTERM), and each records that it arrived. The record is what makes an interrupt reliable:

- numba compiles through ctypes callbacks, which swallow the exception and fail later with
  an unrelated ``RuntimeError``;
- trimesh catches ``BaseException`` around its optional imports, so a Ctrl-C there is lost.

The command line therefore asks :func:`received` before it calls any other exception a bug,
and calls :func:`check` before it writes its outputs and as it ends (docs/design.md §6).
Where an exception would cut work in two (trimesh's imports, starting a process, stopping a
pool), :func:`held` and :func:`deferred` hold both signals to the end of the block instead.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator

#: The signals that :func:`handled` turns into exceptions.
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived (``timeout``, CI, a container's stop): exit code 128 + 15."""


_received: list[int] = []


def _handle(signum, frame) -> None:
    _received.append(signum)
    raise interrupt([signum])


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """Within this block, SIGINT and SIGTERM raise and are recorded (main thread only).

    If one arrived, the handlers are not put back when the block ends: further signals are
    ignored, so that a second Ctrl-C while the command exits neither cuts its clean-up short
    nor changes its exit code (Python puts back the default action of a signal that has a
    handler early in its exit, which a late Ctrl-C would then end with -SIGINT). This is for
    a command line's ``main``, which ends the process after the block.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _received.clear()
    previous = {s: signal.signal(s, _handle) for s in SIGNALS}
    hooks = sys.unraisablehook, sys.excepthook

    # An interrupt that native code reports and drops (a ctypes callback, an extension's
    # PyErr_Print as it imports): no traceback; the command line reports it in one line.
    def quiet_unraisable(unraisable) -> None:
        if not isinstance(unraisable.exc_value, KeyboardInterrupt):
            hooks[0](unraisable)

    def quiet_except(kind, value, trace) -> None:
        if not isinstance(value, KeyboardInterrupt):
            hooks[1](kind, value, trace)

    sys.unraisablehook, sys.excepthook = quiet_unraisable, quiet_except
    try:
        yield
    finally:
        sys.unraisablehook, sys.excepthook = hooks
        if _received:  # the command ends because of a signal: ignore any other one
            for number in previous:
                signal.signal(number, signal.SIG_IGN)
        else:
            for number, handler in previous.items():
                signal.signal(number, handler)


@contextlib.contextmanager
def held(block: bool = False) -> Iterator[list[int]]:
    """Within this block, a SIGINT or SIGTERM that would raise is only recorded.

    For work that an exception must not cut in two: starting a child process, writing a row,
    stopping a process pool. The block yields the list of the signals that arrived in it;
    :func:`deferred` raises them when it ends. A signal whose handler would not raise (the
    default action of SIGTERM outside :func:`handled`, say) keeps it. Main thread only.

    Args:
        block: also block both signals in this thread, so that a process started in the
            block (by fork and exec) starts with them blocked and can set up its own
            handling first; one that arrives is delivered, and recorded, when the block ends.
    """
    arrived: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield arrived
        return

    def hold(signum, frame) -> None:
        _received.append(signum)
        arrived.append(signum)

    previous = {s: signal.getsignal(s) for s in SIGNALS}
    swapped = {s: signal.signal(s, hold) for s, h in previous.items() if callable(h)}
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS) if block else None
    try:
        yield arrived
    finally:
        if mask is not None:  # what arrived meanwhile runs `hold`, still in place
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        for number, handler in swapped.items():
            signal.signal(number, handler)


@contextlib.contextmanager
def deferred(block: bool = False) -> Iterator[None]:
    """Like :func:`held`, then raise the interrupt that arrived in the block, if one did.

    The interrupt wins over an error that the block raised after it: an error it caused (a
    start cut short, a library that gave up) is not the reason the command ends.

    Raises:
        KeyboardInterrupt: SIGINT arrived in the block (:class:`Terminated` for SIGTERM).
    """
    try:
        with held(block) as arrived:
            yield
    except Exception:
        if arrived:
            raise interrupt(arrived) from None
        raise
    if arrived:
        raise interrupt(arrived)


def received() -> KeyboardInterrupt | None:
    """The interrupt that arrived in the :func:`handled` block, or None."""
    if not _received:
        return None
    return interrupt(_received)


def interrupt(arrived: list[int]) -> KeyboardInterrupt:
    """The exception for the signals that arrived: :class:`Terminated` if SIGTERM is one."""
    return Terminated() if signal.SIGTERM in arrived else KeyboardInterrupt()


def check() -> None:
    """Raise the interrupt that arrived in the :func:`handled` block, if a library swallowed it.

    numba's compile and cache callbacks swallow the exception; where nothing fails after it,
    the run would go on as if no signal had come.

    Raises:
        KeyboardInterrupt: SIGINT arrived (:class:`Terminated` for SIGTERM).
    """
    error = received()
    if error is not None:
        raise error


def describe(error: KeyboardInterrupt) -> tuple[str, int]:
    """How an interrupt is named in an error line, and the exit code: 130 or 143."""
    if isinstance(error, Terminated):
        return "terminated (SIGTERM)", 128 + signal.SIGTERM
    return "interrupted", 128 + signal.SIGINT
