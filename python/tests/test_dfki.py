import math

import numpy as np
import pytest

import pendubot_lab as pl
from balance import NEAR_TOP, balance
from dfki_balance import BOOK_K, TopLqr


def test_the_platforms_coordinates_are_q1_from_hanging_and_positions_first():
    seen = []

    class Recorder:
        def get_control_output(self, x, t=None):
            seen.append(np.array(x))
            return np.array([0.0, 0.0])

    run = pl.simulate("book-sim", duration=0.01, controller=pl.DfkiController(Recorder()))
    sampled = run["x"][:-1]
    assert len(seen) == len(sampled) == 10
    for x, ours in zip(seen, sampled):
        assert x == pytest.approx([ours[0] + 0.5 * math.pi, ours[2], ours[1], ours[3]], abs=1e-15)
    assert pl.dfki.from_dfki(pl.dfki.to_dfki([0.1, 0.2, 0.3, 0.4])) == pytest.approx([0.1, 0.2, 0.3, 0.4])


def test_a_dfki_controller_balances_as_the_same_law_written_for_the_library():
    controller = TopLqr(BOOK_K)
    dfki = pl.simulate("book-sim-book-k", set=NEAR_TOP, duration=5.0, controller=pl.DfkiController(controller))
    ours = pl.simulate("book-sim-book-k", set=NEAR_TOP, duration=5.0, controller=balance)
    # The same numbers in another order: equal to rounding.
    assert np.max(np.abs(dfki["x"] - ours["x"])) < 1e-9
    assert controller.calls == 5000


def test_init_is_called_before_each_run():
    controller = TopLqr(BOOK_K)
    adapter = pl.DfkiController(controller)
    pl.simulate("book-sim-book-k", set=NEAR_TOP, duration=0.5, controller=adapter)
    pl.simulate("book-sim-book-k", set=NEAR_TOP, duration=0.2, controller=adapter)
    assert controller.calls == 200


def test_an_elbow_torque_is_refused_in_words():
    class TwoMotors:
        def get_control_output(self, x, t=None):
            return np.array([0.0, 0.5])

    with pytest.raises(pl.ControllerError, match=r"tau2 = 0.5; a pendubot has no motor at the elbow: return \[tau1, 0\] at t = 0.000000 s"):
        pl.simulate("book-sim", duration=0.1, controller=pl.DfkiController(TwoMotors()))


def test_an_object_without_the_interface_is_refused():
    with pytest.raises(TypeError, match="has no get_control_output"):
        pl.DfkiController(object())
