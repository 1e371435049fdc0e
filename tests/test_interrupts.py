"""SIGINT and SIGTERM: raised and recorded while handled, held or deferred in a block."""

import contextlib
import signal
from concurrent.futures import ThreadPoolExecutor

import pytest

from dpct import interrupts


@pytest.fixture
def handlers():
    """Put this process's handlers back: a signal in handled() leaves them ignored."""
    before = {s: signal.getsignal(s) for s in interrupts.SIGNALS}
    yield before
    for number, handler in before.items():
        signal.signal(number, handler)


@pytest.mark.parametrize(
    ("signum", "raised"),
    [(signal.SIGINT, KeyboardInterrupt), (signal.SIGTERM, interrupts.Terminated)],
)
def test_a_signal_while_deferred_is_raised_at_the_end(handlers, signum, raised):
    with interrupts.handled():
        inside = [signal.getsignal(s) for s in interrupts.SIGNALS]
        done = []
        with pytest.raises(raised), interrupts.deferred():
            signal.raise_signal(signum)
            done.append("after the signal")  # not raised here: the block goes on
        assert done == ["after the signal"]
        assert [signal.getsignal(s) for s in interrupts.SIGNALS] == inside
        with interrupts.deferred():  # no signal, nothing raised
            pass
    assert isinstance(interrupts.received(), raised)
    # the command ends because of a signal: a second one, as it exits, is ignored
    assert [signal.getsignal(s) for s in interrupts.SIGNALS] == [signal.SIG_IGN] * 2


def test_nothing_is_held_outside_the_main_thread():
    def held() -> object:
        with interrupts.deferred():
            return signal.getsignal(signal.SIGINT)

    with ThreadPoolExecutor(1) as pool:
        assert pool.submit(held).result() is signal.getsignal(signal.SIGINT)


def test_handled_without_a_signal_puts_the_handlers_back(handlers):
    with interrupts.handled():
        assert signal.getsignal(signal.SIGTERM) is not handlers[signal.SIGTERM]
    assert {s: signal.getsignal(s) for s in interrupts.SIGNALS} == handlers
    assert interrupts.describe(interrupts.Terminated()) == ("terminated (SIGTERM)", 143)
    assert interrupts.describe(KeyboardInterrupt()) == ("interrupted", 130)


def test_an_interrupt_a_library_swallowed_is_raised_by_check(handlers):
    """numba's callbacks swallow the KeyboardInterrupt; the record still ends the command."""
    with pytest.raises(KeyboardInterrupt), interrupts.handled():
        interrupts.check()  # nothing arrived: nothing raised
        with contextlib.suppress(KeyboardInterrupt):  # as a ctypes callback does
            signal.raise_signal(signal.SIGINT)
        interrupts.check()


def test_native_code_prints_no_traceback_for_an_interrupt(handlers, capsys):
    """An extension's PyErr_Print reports through sys.excepthook: quiet for an interrupt."""
    import sys

    before = sys.excepthook
    with interrupts.handled():
        sys.excepthook(KeyboardInterrupt, KeyboardInterrupt(), None)
        sys.excepthook(ValueError, ValueError("shown"), None)
    assert sys.excepthook is before
    err = capsys.readouterr().err
    assert "KeyboardInterrupt" not in err and "ValueError: shown" in err


def test_an_interrupt_in_a_deferred_block_wins_over_the_error_it_caused(handlers):
    """A start cut short by Ctrl-C fails; the command ends because of the Ctrl-C."""
    with interrupts.handled(), pytest.raises(KeyboardInterrupt), interrupts.deferred():
        signal.raise_signal(signal.SIGINT)
        raise OSError("the child's pipe closed")
    with pytest.raises(OSError, match="no signal"), interrupts.deferred():
        raise OSError("no signal: the error stands")
