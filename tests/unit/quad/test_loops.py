"""The loops' states (ddpi_mav.quad.loops) and the settings' parsing (ddpi_mav.quad.loop_settings)."""

import numpy as np
import pytest

from ddpi_mav.errors import ConfigError
from ddpi_mav.quad import loop_settings, loops


def test_states_are_interleaved_and_angle_errors_wrapped():
    x = loops.position_state([1, 2, 3], [4, 5, 6])
    np.testing.assert_array_equal(x, [1, 4, 2, 5, 3, 6])
    a = loops.attitude_state([[0.1, 0.2, 3.1]], [[1, 2, 3]])
    np.testing.assert_array_equal(a, [[0.1, 1, 0.2, 2, 3.1, 3]])
    X = loops.augmented(a[0], [0, 0, 0, 0, -3.1, 0], loops.ANGLE_INDICES)
    assert X[4] == pytest.approx(6.2 - 2 * np.pi)  # 3.1 - (-3.1) wrapped
    np.testing.assert_array_equal(X[6:], [0, 0, 0, 0, -3.1, 0])


def test_diagonal_parsing():
    assert loop_settings.diagonal("100", 6, "q") == (100.0,) * 6
    assert loop_settings.diagonal("300,0.3", 6, "q") == (300.0, 0.3) * 3
    assert loop_settings.diagonal([1, 2, 3], 3, "r") == (1.0, 2.0, 3.0)
    for bad in ("1,2,3", "-1", "x"):
        with pytest.raises(ConfigError):
            loop_settings.diagonal(bad, 6, "q")
