import numpy as np
import pytest

from ddpi_mav.errors import DataError
from ddpi_mav.learn import Trajectory


def _data(n=10, nx=3, m=2):
    t = np.linspace(0.0, 1.0, n)
    return t, np.zeros((n, nx)), np.zeros((n, m))


def test_accepts_both_input_lengths_and_holds_u_between_samples():
    t, X, u = _data()
    u[:, 0] = np.arange(10)
    full = Trajectory(t, X, u)
    short = Trajectory(t, X, u[:-1])
    assert full.u_hold.shape == short.u_hold.shape == (9, 2)
    np.testing.assert_array_equal(full.u_hold, short.u_hold)
    assert (full.n_samples, full.n_states, full.n_inputs, full.duration_s) == (10, 3, 2, 1.0)
    assert Trajectory(t, X, np.ones(9)).n_inputs == 1


def test_arrays_are_copied_and_read_only():
    t, X, u = _data()
    traj = Trajectory(t, X, u)
    X[0, 0] = 5.0
    assert traj.X[0, 0] == 0.0
    with pytest.raises(ValueError):
        traj.X[0, 0] = 1.0


@pytest.mark.parametrize("name, index", [("X", (4, 2)), ("u", (7, 1)), ("t", (3,))])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_values_name_the_index(name, index, bad):
    t, X, u = _data()
    {"t": t, "X": X, "u": u}[name][index] = bad
    with pytest.raises(DataError, match=rf"{name}\[{', '.join(map(str, index))}\]") as err:
        Trajectory(t, X, u)
    assert isinstance(err.value, ValueError)


def test_last_input_row_is_not_checked_because_it_is_never_applied():
    t, X, u = _data()
    u[-1] = np.nan
    assert Trajectory(t, X, u).u_hold.shape == (9, 2)


def test_non_increasing_time_names_the_index():
    t, X, u = _data()
    t[6] = t[5]
    with pytest.raises(DataError, match="index 6"):
        Trajectory(t, X, u)
    t[6] = t[5] - 0.01
    with pytest.raises(DataError, match="strictly increasing at index 6"):
        Trajectory(t, X, u)


@pytest.mark.parametrize("X_shape, u_shape", [((9, 3), (10, 2)), ((10, 3), (8, 2)), ((10, 3, 1), (10, 2))])
def test_shape_mismatch(X_shape, u_shape):
    with pytest.raises(DataError, match="shape"):
        Trajectory(np.linspace(0, 1, 10), np.zeros(X_shape), np.zeros(u_shape))


def test_too_short():
    with pytest.raises(DataError, match="at least 2"):
        Trajectory([0.0], [[0.0]], [[0.0]])
