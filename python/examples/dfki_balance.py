"""A controller written for the DFKI platform (its AbstractController interface,
its coordinates: q1 from hanging down, state [q1, q2, dq1, dq2], output [tau1, tau2]),
run unchanged through pendubot_lab.DfkiController.

Run: python examples/dfki_balance.py
"""

import math

import numpy as np

import pendubot_lab as pl

try:
    from double_pendulum.controller.abstract_controller import AbstractController
except ImportError:

    class AbstractController:
        """The platform's interface, as far as a controller and its simulator use it."""

        def init(self):
            self.init_()

        def init_(self):
            pass

        def get_control_output(self, x, t=None):
            return self.get_control_output_(x, t)


class TopLqr(AbstractController):
    """u = -K (x - goal) at the platform's goal (pi, 0, 0, 0), on its state
    [q1, q2, dq1, dq2]; a pendubot: no elbow torque."""

    def __init__(self, k):
        super().__init__()
        # K on (q1 - pi, q2, dq1, dq2), the platform's order.
        self.k = np.asarray(k, dtype=float)
        self.calls = 0

    def init_(self):
        self.calls = 0

    def get_control_output_(self, x, t=None):
        self.calls += 1
        y = np.array([x[0] - math.pi, x[1], x[2], x[3]])
        y[:2] = (y[:2] + math.pi) % (2.0 * math.pi) - math.pi
        return np.array([-float(self.k @ y), 0.0])


# The book's balancing gains, in the platform's order (q1, q2, dq1, dq2).
BOOK_K = (-16.46, -16.24, -3.13, -2.07)
NEAR_TOP = {"initial.q1": 0.5 * math.pi + 0.05, "initial.q2": -0.05}

if __name__ == "__main__":
    controller = TopLqr(BOOK_K)
    run = pl.simulate("book-sim-book-k", set=NEAR_TOP, duration=5.0, controller=pl.DfkiController(controller))
    q1, q2 = run["x"][-1, 0], run["x"][-1, 2]
    print(f"after 5 s: q1 - pi/2 = {q1 - 0.5 * math.pi:.2e} rad, q2 = {q2:.2e} rad, {controller.calls} calls")
