"""tools/px4_inner_loop.py: the stub's PX4-profile attitude loop linearised from its parameters (route a) agrees
with the one identified from a noise-free in-process flight of the engine (route b)."""

import numpy as np
import pytest

from ddpi_mav.yardstick import px4_inner_loop as inner_loop
from sitl_stub.params import VehicleParams
from tools import px4_inner_loop

pytestmark = pytest.mark.timeout(120)


def test_linearised_and_identified_inner_loops_agree():
    """Route b is the nonlinear engine (quaternions, allocation, RK4) at a 0.03 rad peak set-point: its small-angle
    error is ~phi^2/6 ~ 1.5e-4 and it measures 9e-5 from route a; 1e-3 is 10x that, while one tick (4 ms) of
    timing or the gyro filter left out moves the phase at the top line (24 rad/s) by ~0.1 rad, 100x the bound."""
    vehicle = VehicleParams.for_profile("px4")
    w, G_b = px4_inner_loop.identify(vehicle, "roll", settle_s=3.0)
    G_a = inner_loop.linear_attitude_loop(inner_loop.px4_loop_parameters(vehicle, "roll")).response(w)
    assert np.max(np.abs(G_a - G_b) / np.abs(G_a)) < 1e-3
    for dead in (True, False):
        fa, fb = (inner_loop.fit_second_order(w, G, dead) for G in (G_a, G_b))
        np.testing.assert_allclose([fb.wn_rad_s, fb.zeta, fb.dead_time_s], [fa.wn_rad_s, fa.zeta, fa.dead_time_s],
                                   rtol=1e-3, atol=1e-5)
    fit = inner_loop.fit_second_order(w, G_a)
    assert 9.0 < fit.wn_rad_s < 13.0 and 0.4 < fit.zeta < 0.8 and 0.02 < fit.dead_time_s < 0.1  # PX4 SIH's ballpark
