"""The auto-mode formulas against PX4 v1.14's (rtl.cpp return altitude, land speed ramp), worked by hand."""

from __future__ import annotations

import math

import pytest

from sitl_stub.navigator import approach_velocity, descent_speed, return_altitude
from sitl_stub.params import VehicleParams
from sitl_stub.px4params import ParamTable, default_params


def _params(**over):
    return ParamTable(default_params(VehicleParams()), over)


@pytest.mark.parametrize("dist, height, expected", [
    (1.5, 2.5, 3.0),     # within NAV_ACC_RAD 2: 2 d = 3 m, above the current 2.5
    (1.0, 2.5, 2.5),     # 2 d = 2 m is below the current altitude: stay
    (7.2, 3.0, 7.2),     # inside RTL_MIN_DIST 10: the 45 deg cone, d / tan 45
    (3.0, 1.0, 4.0),     # cone 3 m, but at least 2 NAV_ACC_RAD outside the acceptance radius
    (15.0, 2.5, 60.0),   # beyond RTL_MIN_DIST: RTL_RETURN_ALT
    (15.0, 70.0, 70.0),  # never descends to return
])
def test_return_altitude_is_px4s_cone_rule(dist, height, expected):
    assert return_altitude(dist, height, _params()) == pytest.approx(expected)


def test_return_altitude_without_cone_and_the_landing_speed_ramp():
    assert return_altitude(3.0, 1.0, _params(RTL_CONE_ANG=0, RTL_RETURN_ALT=6.0)) == 6.0
    p = _params()
    assert [descent_speed(h, p) for h in (20.0, 10.0, 7.5, 5.0, 1.0)] == pytest.approx([1.5, 1.5, 1.1, 0.7, 0.7])


def test_approach_brakes_to_stop_at_the_target():
    v = [math.hypot(*approach_velocity((0.0, 0.0, 0.0), (d, 0.0), 5.0, 3.0, 0.95)) for d in (20.0, 3.0, 0.1)]
    assert v == pytest.approx([5.0, 2.85, 0.095])  # cruise, then MPC_XY_P d
    vn, ve = approach_velocity((1.0, 1.0, 0.0), (1.0, 3.0, 0.0), 5.0, 3.0, 3.0)  # a stiffer P: sqrt(2 a d) brakes
    assert (vn, ve) == pytest.approx((0.0, math.sqrt(12.0)))
