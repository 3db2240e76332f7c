"""Pendubot Lab in Python: the simulator, robustness protocols and basin maps of the
pendubot (Fantoni and Lozano's energy-based swing-up), with controllers written in
Python run inside the simulated plant, sensors and motor.

- ``simulate(scenario, ...)``: one run, its trace as NumPy arrays and its summary.
- ``robustness(scenario, protocol="dfki-v1", ...)``: the protocol's scores (as
  ``pendubot robustness --json`` writes them) and its runs.
- ``basin(scenario, x=..., y=..., ...)``: a start map or a gain map.

Each takes ``controller=callable(t, x_measured) -> tau``, called at each control instant
on the measurement ``[q1, dq1, q2, dq2]`` (the library's coordinates, see
docs/physics.md); ``DfkiController`` runs a controller written for the DFKI platform's
``AbstractController`` unchanged.
"""

from ._pendubot_lab import (
    ControllerError,
    PendubotError,
    basin,
    presets,
    robustness,
    simulate,
)
from .dfki import DfkiController

__all__ = [
    "ControllerError",
    "DfkiController",
    "PendubotError",
    "basin",
    "presets",
    "robustness",
    "simulate",
]
