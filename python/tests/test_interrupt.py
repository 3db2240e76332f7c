import contextlib
import os
import signal
import threading
import time

import pytest

import pendubot_lab as pl


@pytest.fixture(autouse=True)
def python_handles_ctrl_c():
    # A process a shell without job control starts in the background inherits SIGINT
    # ignored, and Python then installs no handler of its own: give it the one an
    # interactive Python has, so that Ctrl+C is what these tests send.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def ctrl_c_after(seconds):
    # Cancelled when the block ends, so that a call that ends first fails its test
    # ("DID NOT RAISE") instead of interrupting the next one.
    timer = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


def test_ctrl_c_stops_a_long_native_run():
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt), ctrl_c_after(0.3):
        # 10^9 steps: minutes of work.
        pl.simulate("book-sim", duration=1e6, every=1_000_000)
    assert time.monotonic() - start < 5.0


def test_ctrl_c_stops_a_python_controller_between_calls():
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt), ctrl_c_after(0.3):
        # 672 runs, 3.4 million calls of the controller: seconds of work.
        pl.robustness("dfki-pendubot", controller=lambda t, x: 0.0, progress=False)
    assert time.monotonic() - start < 5.0


def test_ctrl_c_stops_a_native_protocol():
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt), ctrl_c_after(0.3):
        # The book's protocol on the book's pendubot: 209 runs of up to 300 000 steps,
        # about 12 s of CPU.
        pl.robustness("book-sim", protocol="book", progress=False)
    assert time.monotonic() - start < 5.0
