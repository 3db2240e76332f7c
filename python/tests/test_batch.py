import numpy as np
import pytest

import pendubot_lab as pl

SMALL = dict(x="initial.q1:-1:1", y="initial.q2:-1:1", grid=4, duration=2.0)


def test_robustness_scores_have_the_command_lines_json_keys():
    r = pl.robustness("dfki-pendubot", protocol="dfki-v1")
    s = r["scores"]
    assert list(s) == ["model", "velocity_noise", "torque_noise", "torque_step_response", "time_delay", "overall"]
    assert all(0.0 <= v <= 1.0 for v in s.values())
    assert s["overall"] == pytest.approx(np.mean([v for k, v in s.items() if k != "overall"]))
    runs = r["runs"]
    assert len(runs["success"]) == 672
    assert len(runs["criterion"]) == 672
    # A run succeeds exactly when it reached the box.
    assert np.array_equal(runs["success"], ~np.isnan(runs["swing_up_time"]))


def test_robustness_with_a_python_controller_runs_every_run_through_it():
    class Idle:
        """Zero torque; counts its calls per run (reset() starts each run)."""

        def __init__(self):
            self.runs = []

        def reset(self):
            self.runs.append(0)

        def __call__(self, t, x):
            self.runs[-1] += 1
            return 0.0

    idle = Idle()
    r = pl.robustness("dfki-pendubot", protocol="dfki-v1", controller=idle, progress=False)
    # A motor that never moves swings nothing up.
    assert r["scores"]["overall"] == 0.0
    assert len(idle.runs) == 672
    assert r["controller_calls"] == sum(idle.runs)
    # Each control instant of the 10 s horizon at the protocol's 2 ms; fewer only
    # where a run stopped early (the model sweep's negative friction runs away).
    for n, criterion in zip(idle.runs, r["runs"]["criterion"]):
        assert n == 5000 or (n < 5000 and criterion == "model")
    assert idle.runs.count(5000) > 600


def test_a_failing_controller_ends_robustness_with_its_error():
    def bad(t, x):
        if t > 1.0:
            raise RuntimeError("gave up")
        return 0.0

    with pytest.raises(pl.ControllerError, match=r"raised RuntimeError: gave up at t = 1\.002000 s"):
        pl.robustness("dfki-pendubot", controller=bad)


def test_basin_maps_cells_as_rows_of_y_and_columns_of_x():
    m = pl.basin("book-sim", **SMALL)
    assert m["class"].shape == (4, 4)
    assert m["x"] == pytest.approx([-0.75, -0.25, 0.25, 0.75])
    assert sum(m["counts"].values()) == 16
    assert m["classes"] == ["balanced", "lost", "never", "diverged"]


def test_basin_with_a_python_controller_calls_it_in_every_cell():
    m = pl.basin("book-sim", **SMALL, controller=lambda t, x: 0.0)
    assert m["controller_calls"] == 16 * 2000
    assert m["counts"]["never"] == 16
    assert np.all(m["peak_tau"] == 0.0)


def test_bad_axes_and_protocols_get_the_command_lines_messages():
    with pytest.raises(pl.PendubotError, match="unknown protocol 'v9'"):
        pl.robustness(protocol="v9")
    with pytest.raises(pl.PendubotError, match="x: axis 'initial.q1'"):
        pl.basin(x="initial.q1", y="initial.q2:-1:1")
    with pytest.raises(pl.PendubotError, match="grid '0x'"):
        pl.basin(x="initial.q1:-1:1", y="initial.q2:-1:1", grid="0x")
