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


def interrupt_after(seconds):
    threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT)).start()


def test_ctrl_c_stops_a_long_native_run():
    interrupt_after(0.3)
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        # 10^9 steps: minutes of work.
        pl.simulate("book-sim", duration=1e6, every=1_000_000)
    assert time.monotonic() - start < 5.0


def test_ctrl_c_stops_a_python_controller_between_calls():
    interrupt_after(0.3)
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        pl.robustness("dfki-pendubot", controller=lambda t, x: 0.0, progress=False)
    assert time.monotonic() - start < 5.0


def test_ctrl_c_stops_a_native_protocol():
    interrupt_after(0.2)
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        pl.robustness("dfki-pendubot", protocol="dfki-v2")
    assert time.monotonic() - start < 5.0
