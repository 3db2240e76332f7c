"""A Python controller: the book's linear balancer u = -K e (the printed gains, sign
corrected, as the scenario book-sim-book-k has them), started near the top.

Run: python examples/balance.py
"""

import math

import pendubot_lab as pl

# The book's balancing gains on e = (q1 - pi/2, dq1, q2, dq2), docs/physics.md.
K = (-16.46, -3.13, -16.24, -2.07)


def wrap(a):
    """An angle wrapped into (-pi, pi], as the library wraps it."""
    w = a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))
    return w + 2.0 * math.pi if w <= -math.pi else w


def balance(t, x):
    """tau1 at time t (s) from the measured x = [q1, dq1, q2, dq2]."""
    e = (wrap(x[0] - 0.5 * math.pi), x[1], wrap(x[2]), x[3])
    return -(K[0] * e[0] + K[1] * e[1] + K[2] * e[2] + K[3] * e[3])


NEAR_TOP = {"initial.q1": 0.5 * math.pi + 0.05, "initial.q2": -0.05}

if __name__ == "__main__":
    run = pl.simulate("book-sim-book-k", set=NEAR_TOP, duration=5.0, controller=balance)
    q1, q2 = run["x"][-1, 0], run["x"][-1, 2]
    print(f"after 5 s: q1 - pi/2 = {q1 - 0.5 * math.pi:.2e} rad, q2 = {q2:.2e} rad")
    print(f"{run['summary']['controller_calls']} calls, peak torque {run['summary']['peak_tau']:.3f} N m")
