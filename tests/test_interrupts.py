"""SIGINT and SIGTERM: raised and recorded while handled, deferred while held."""

import signal
from concurrent.futures import ThreadPoolExecutor

import pytest

from dpct import interrupts


@pytest.mark.parametrize(
    ("signum", "raised"),
    [(signal.SIGINT, KeyboardInterrupt), (signal.SIGTERM, interrupts.Terminated)],
)
def test_a_signal_while_held_is_raised_at_the_end_and_the_handlers_put_back(signum, raised):
    with interrupts.handled():
        handlers = [signal.getsignal(s) for s in interrupts.SIGNALS]
        done = []
        with pytest.raises(raised), interrupts.held():
            signal.raise_signal(signum)
            done.append("after the signal")  # not raised here: the block goes on
        assert done == ["after the signal"]
        assert [signal.getsignal(s) for s in interrupts.SIGNALS] == handlers
        with interrupts.held():  # no signal, nothing raised
            pass
    assert isinstance(interrupts.received(), raised)


def test_nothing_is_held_outside_the_main_thread():
    def held() -> object:
        with interrupts.held():
            return signal.getsignal(signal.SIGINT)

    with ThreadPoolExecutor(1) as pool:
        assert pool.submit(held).result() is signal.getsignal(signal.SIGINT)


def test_handled_puts_the_handlers_back_and_names_each_signal():
    before = [signal.getsignal(s) for s in interrupts.SIGNALS]
    with pytest.raises(interrupts.Terminated), interrupts.handled():
        signal.raise_signal(signal.SIGTERM)
    assert [signal.getsignal(s) for s in interrupts.SIGNALS] == before
    assert interrupts.describe(interrupts.Terminated()) == ("terminated (SIGTERM)", 143)
    assert interrupts.describe(KeyboardInterrupt()) == ("interrupted", 130)
