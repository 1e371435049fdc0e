"""Interrupts: SIGINT and SIGTERM end a command cleanly, even where a library hides them.

While :func:`handled` is active, SIGINT raises :class:`KeyboardInterrupt` and SIGTERM raises
:class:`Terminated` (a subclass, so that every clean-up an interrupt runs also runs for
SIGTERM), and each records that it arrived. The record is what makes an interrupt reliable:

- numba compiles through ctypes callbacks, which swallow the exception and fail later with
  an unrelated ``RuntimeError``;
- trimesh catches ``BaseException`` around its optional imports, so a Ctrl-C there is lost.

The command line therefore asks :func:`received` before it calls any other exception a bug,
and code after such a library calls :func:`check` (docs/design.md §6). Where a library would
be left half done by an exception (trimesh's imports), :func:`held` defers both signals to
the end of the block instead.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator

#: The signals that end a command.
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived (``timeout``, CI, a container's stop): exit code 128 + 15."""


_received: list[int] = []


def _handle(signum, frame) -> None:
    _received.append(signum)
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """Within this block, SIGINT and SIGTERM raise and are recorded (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _received.clear()
    previous = {s: signal.signal(s, _handle) for s in SIGNALS}
    hook = sys.unraisablehook

    def quiet(unraisable) -> None:  # the interrupt a callback swallowed: no traceback
        if not isinstance(unraisable.exc_value, KeyboardInterrupt):
            hook(unraisable)

    sys.unraisablehook = quiet
    try:
        yield
    finally:
        sys.unraisablehook = hook
        for number, handler in previous.items():
            signal.signal(number, handler)


@contextlib.contextmanager
def held() -> Iterator[None]:
    """Within this block SIGINT and SIGTERM are only recorded; at its end they are raised.

    trimesh catches ``BaseException`` around most of its imports and some of its work, so an
    interrupt raised inside is swallowed (the export went on, and the run ended with exit 0).
    Held, it arrives late by the rest of the block at most (the replay's imports and meshes:
    1.8-4.1 s for the UR5 on a busy 2-core machine), but it is never lost, and the library
    is never left half imported. At the end each handler is put back and each signal that
    came is raised again, so it does what it would have done. Nothing is held outside the
    main thread, where Python runs no signal handler, nor where a handler was not set from
    Python and could not be put back.
    """
    previous = {s: signal.getsignal(s) for s in SIGNALS}
    if threading.current_thread() is not threading.main_thread() or None in previous.values():
        yield
        return
    caught: list[int] = []
    for number in SIGNALS:
        signal.signal(number, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
        for number in dict.fromkeys(caught):
            signal.raise_signal(number)


def received() -> KeyboardInterrupt | None:
    """The interrupt that arrived in the :func:`handled` block, or None."""
    if not _received:
        return None
    return Terminated() if signal.SIGTERM in _received else KeyboardInterrupt()


def check() -> None:
    """Raise the interrupt that arrived, if a library swallowed it.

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
