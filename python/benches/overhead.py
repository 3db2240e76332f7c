"""The cost of a Python controller per call, above the callable's own time.

Three timings of N control instants (book-sim, dt = 1 ms, sampled every step), best of
REPEATS each: the run with the scenario's own law, the run with a Python controller
that returns 0, and the callable alone called N times from Python on a prepared
state. The overhead per call is (python - native) / N - own / N: what the package adds
to a call (the measurement as a NumPy array, the call, the checks of the result, the
watch on its time).

Run: python benches/overhead.py
"""

import time

import numpy as np

import pendubot_lab as pl

N = 200_000
REPEATS = 7


def zero(t, x):
    return 0.0


def best(f):
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        f()
        times.append(time.perf_counter() - start)
    return min(times)


def main():
    seconds = N * 1e-3
    native = best(lambda: pl.simulate("book-sim", set={"sim.control_period": 0.001}, duration=seconds, every=N))
    python = best(lambda: pl.simulate("book-sim", duration=seconds, every=N, controller=zero))
    x = np.zeros(4)

    def alone():
        for k in range(N):
            zero(0.001 * k, x)

    own = best(alone)
    per = 1e6 / N
    print(f"native run {native * per:.3f} us/step, with the Python controller {python * per:.3f} us/step")
    print(f"the callable alone {own * per:.3f} us/call")
    print(f"overhead per call above the callable's own time: {(python - native - own) * per:.3f} us")


if __name__ == "__main__":
    main()
