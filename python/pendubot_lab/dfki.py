"""A controller written for the DFKI underactuated lab's double pendulum platform
(its ``AbstractController``: ``get_control_output(x, t)``, ``init()``) run unchanged
inside Pendubot Lab's plant.

The platform's state is ``[q1', q2, dq1, dq2]`` with ``q1'`` measured from hanging down
(``q1' = q1 + pi/2`` of the library's ``q1``, from the horizontal), ``q2`` and both
speeds as the library's; its output is ``[tau1, tau2]``. A pendubot has no motor at the
elbow, so ``tau2`` must be 0.
"""

import math

import numpy as np

__all__ = ["DfkiController", "to_dfki", "from_dfki"]


def to_dfki(x):
    """The library's ``[q1, dq1, q2, dq2]`` as the platform's ``[q1', q2, dq1, dq2]``."""
    return np.array([x[0] + 0.5 * math.pi, x[2], x[1], x[3]])


def from_dfki(x):
    """The platform's ``[q1', q2, dq1, dq2]`` as the library's ``[q1, dq1, q2, dq2]``."""
    return np.array([x[0] - 0.5 * math.pi, x[2], x[1], x[3]])


class DfkiController:
    """``controller=DfkiController(c)``: calls ``c.get_control_output(x, t)`` at each
    control instant on the measurement in the platform's coordinates, and ``c.init()``
    (where it has one) before each run, as the platform's simulator does."""

    def __init__(self, controller):
        if not callable(getattr(controller, "get_control_output", None)):
            raise TypeError(
                f"DfkiController: {controller!r} has no get_control_output(x, t); "
                "give an instance of a DFKI AbstractController"
            )
        self.controller = controller
        self._output = controller.get_control_output

    def reset(self):
        """Before each run: the controller's ``init()``, if it has one."""
        init = getattr(self.controller, "init", None)
        if callable(init):
            init()

    def __call__(self, t, x):
        u = np.asarray(self._output(to_dfki(x), t), dtype=float)
        if u.shape != (2,):
            raise ValueError(
                f"get_control_output returned an array of shape {u.shape}; "
                "the platform's controllers return [tau1, tau2]"
            )
        if u[1] != 0.0:
            raise ValueError(
                f"get_control_output returned tau2 = {float(u[1])!r}; a pendubot has no motor "
                "at the elbow: return [tau1, 0]"
            )
        return u[0]
