import math

import numpy as np
import pytest

import pendubot_lab as pl
from balance import NEAR_TOP, balance


def test_a_run_without_a_controller_gives_the_command_lines_report_and_trace():
    run = pl.simulate("book-sim", duration=2.0)
    assert run["x"].shape == (2001, 4)
    assert run["t"][-1] == 2.0
    # E~(0) = -2.825 J, as the axes of figure 5.2 show.
    assert abs(run["energy_error"][0] + 2.825) < 1e-3
    # dV/dt = -dq1^2 (5.26): V falls by the dissipation.
    v = run["lyapunov"]
    assert np.all(np.diff(v) <= 1e-9)
    assert abs(v[0] - run["summary"]["dissipation"] - v[-1]) < 1e-6 * v[0]
    assert run["report"].startswith("scenario        book-sim")
    assert "measured" not in run


def test_every_keeps_one_sample_in_n():
    full = pl.simulate("book-sim", duration=1.0)
    sparse = pl.simulate("book-sim", duration=1.0, every=10)
    assert np.array_equal(sparse["x"], full["x"][::10])


def test_a_python_balancer_runs_the_very_loop_of_the_same_law_in_the_library():
    # The scenario's own balancer has the same gains: sampled every step, the two
    # runs agree to the bit.
    keys = dict(NEAR_TOP, **{"sim.control_period": 0.001})
    native = pl.simulate("book-sim-book-k", set=keys, duration=5.0)
    python = pl.simulate("book-sim-book-k", set=NEAR_TOP, duration=5.0, controller=balance)
    assert native["summary"]["switched_at"] == 0.0
    assert np.array_equal(native["x"], python["x"])
    assert np.array_equal(native["tau"], python["tau"])
    # E~ and the swing-up's V (5.21) of the scenario's model, as for its own laws.
    assert np.array_equal(native["energy_error"], python["energy_error"])
    assert np.array_equal(native["lyapunov"], python["lyapunov"])
    assert python["summary"]["controller_calls"] == 5000
    assert np.max(np.abs(python["x"][-1] - [0.5 * math.pi, 0, 0, 0])) < 1e-3


def test_the_controller_is_called_at_control_instants_on_the_measurement():
    seen = []

    def record(t, x):
        seen.append((t, x.copy()))
        return 0.0

    keys = {"sim.control_period": 0.004, "sensor.encoder_counts": 200}
    run = pl.simulate("book-sim", set=keys, duration=0.1, controller=record)
    assert [t for t, _ in seen] == pytest.approx([0.004 * k for k in range(25)])
    assert run["summary"]["controller_calls"] == 25
    # The encoder's 200 counts per revolution: each angle a whole count.
    count = 2 * math.pi / 200
    for _, x in seen:
        assert abs(x[0] / count - round(x[0] / count)) < 1e-9
    assert "measured" in run


def test_a_controller_that_raises_is_named_with_the_time_and_state():
    def bad(t, x):
        if t >= 0.5:
            raise ZeroDivisionError("no torque here")
        return 0.0

    with pytest.raises(pl.ControllerError, match=r"raised ZeroDivisionError: no torque here at t = 0\.500000 s on the measured state \(q1, dq1, q2, dq2\) = \(") as e:
        pl.simulate("book-sim", duration=1.0, controller=bad)
    assert isinstance(e.value.__cause__, ZeroDivisionError)


@pytest.mark.parametrize(
    "returned, words",
    [
        (float("nan"), "returned NaN at t = 0.000000 s"),
        (float("inf"), "returned inf at t = 0.000000 s"),
        (np.zeros(2), r"returned an array of shape \(2,\) at t = 0.000000 s"),
        (np.zeros(1), r"returned an array of shape \(1,\) at t = 0.000000 s"),
        ("1.0", r"returned a str \('1.0'\) at t = 0.000000 s"),
        (None, r"returned a NoneType \(None\) at t = 0.000000 s"),
    ],
)
def test_a_controller_that_returns_anything_but_one_finite_number_is_refused(returned, words):
    with pytest.raises(pl.ControllerError, match=words + r" on the measured state .*; return one finite number"):
        pl.simulate("book-sim", duration=1.0, controller=lambda t, x: returned)


def test_numpy_scalars_and_zero_d_arrays_are_torques():
    for value in (np.float32(0.0), np.array(0.0), 0):
        run = pl.simulate("book-sim", duration=0.01, controller=lambda t, x: value)
        assert run["summary"]["peak_tau"] == 0.0


def test_a_controller_stuck_in_a_loop_is_stopped_at_its_time_limit():
    def stuck(t, x):
        while t > 0.05:
            pass
        return 0.0

    with pytest.raises(pl.ControllerError, match=r"ran for 0\.[0-9]+ s, more than call_timeout = 0.2 s, at t = 0\.051000 s"):
        pl.simulate("book-sim", duration=1.0, controller=stuck, call_timeout=0.2)
    # The interpreter goes on with nothing pending.
    assert pl.simulate("book-sim", duration=0.01, controller=lambda t, x: 0.0)["summary"]["steps"] == 10


def test_bad_input_gets_the_command_lines_message():
    with pytest.raises(pl.PendubotError, match="unknown scenario 'nope': not a preset"):
        pl.simulate("nope")
    with pytest.raises(pl.PendubotError, match=r"gains.ke=-1: out of range; gains.ke must be in \(0, 1e6\]"):
        pl.simulate(set={"gains.ke": -1})
    with pytest.raises(pl.PendubotError, match="is not callable"):
        pl.simulate(controller=3)
    with pytest.raises(pl.PendubotError, match="call_timeout = 0"):
        pl.simulate(controller=lambda t, x: 0.0, call_timeout=0)


def test_a_dict_of_keys_is_a_scenario_on_top_of_book_sim():
    a = pl.simulate({"initial.q1": 0.3, "gains.ke": 6}, duration=0.5)
    b = pl.simulate("book-sim", set={"initial.q1": 0.3, "gains.ke": 6.0}, duration=0.5)
    assert np.array_equal(a["x"], b["x"])
    assert a["x"][0, 0] == 0.3


def test_a_scenario_file_is_read_as_its_preset():
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[2] / "assets" / "scenarios" / "dfki-pendubot.toml"
    a = pl.simulate(path, duration=0.5)
    b = pl.simulate("dfki-pendubot", duration=0.5)
    assert np.array_equal(a["x"], b["x"])
    assert a["report"] == b["report"]


def test_a_key_of_another_type_is_refused_in_words():
    with pytest.raises(pl.PendubotError, match=r"set gains.ke: the value \[1\] is a list; give a number, a bool or a string"):
        pl.simulate(set={"gains.ke": [1]})
    with pytest.raises(pl.PendubotError, match="give a preset name, a TOML file or a dict of keys"):
        pl.simulate(3.5)
