"""Imported last by the forkserver of a sweep's pool: give back SIGTERM, and SIGINT's handler.

dpct starts the forkserver with SIGINT and SIGTERM blocked (``interrupts.held(block=True)``)
so that a Ctrl-C or SIGTERM sent to the whole process group while it imports dpct neither
prints a traceback nor kills it half started. Once the imports are done this module gives
them back, so that the processes the server forks, dpct's workers or anyone else's, start
with the usual signal handling; a SIGINT that arrived meanwhile is dropped, as the server
ignores Ctrl-C anyway. In a process where the signals are not blocked it does nothing.
"""

from __future__ import annotations

import signal


def _unblock() -> None:
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    if signal.SIGINT in blocked:
        handler = signal.getsignal(signal.SIGINT)
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # drops one that is pending
        signal.signal(signal.SIGINT, handler)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, [s for s in blocked if s in _SIGNALS])


_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_unblock()
