"""The stub's plant against closed-form answers and conservation laws."""

from __future__ import annotations

import math
import random

import pytest

from sitl_stub import quat
from sitl_stub.dynamics import FastRK4, Quadrotor, derivative, rk4_step
from sitl_stub.params import VehicleParams

DT = 0.002
P = VehicleParams()


def _random_state(rng: random.Random) -> tuple:
    q = quat.normalize(tuple(rng.uniform(-1, 1) for _ in range(4)))
    return (*(rng.uniform(-5, 5) for _ in range(6)), *q, *(rng.uniform(-3, 3) for _ in range(3)))


def test_fast_rk4_equals_the_reference_rk4():
    p = VehicleParams(drag_linear_n_s_m=0.4, drag_angular_nm_s_rad=0.01, wind_ned_m_s=(2, -1, 0.5), payload_kg=0.3,
                      inertia_kgm2=(4e-3, 6e-3, 9e-3))
    fast, rng = FastRK4(p, DT), random.Random(0)
    for _ in range(200):
        x = _random_state(rng)
        thrust, tau = rng.uniform(0, 40), (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-0.2, 0.2))
        ref = rk4_step(x, thrust, tau, p, DT)
        assert max(abs(a - b) for a, b in zip(ref, fast.step(x, thrust, tau))) < 1e-12


def test_torque_free_asymmetric_body_conserves_energy_and_angular_momentum():
    p = VehicleParams(inertia_kgm2=(1e-3, 2e-3, 3e-3))
    j = p.inertia_kgm2
    x = (0, 0, -10, 0, 0, 0, 1, 0, 0, 0, 1.0, 0.5, 2.0)
    fast = FastRK4(p, DT)

    def invariants(s):
        w = s[10:13]
        energy = sum(ji * wi * wi for ji, wi in zip(j, w)) / 2
        h_body = tuple(ji * wi for ji, wi in zip(j, w))
        q = s[6:10]
        h_ned = quat.rotate_to_body(quat.conj(q), h_body)  # R h: body -> NED
        return energy, h_ned

    e0, h0 = invariants(x)
    for _ in range(500):  # 1 s
        x = fast.step(x, 0.0, (0.0, 0.0, 0.0))
    e1, h1 = invariants(x)
    assert e1 == pytest.approx(e0, rel=1e-9)
    assert max(abs(a - b) for a, b in zip(h0, h1)) < 1e-9 * max(map(abs, h0))


def test_level_constant_thrust_gives_closed_form_vertical_motion():
    plant = Quadrotor(P, DT, (0, 0, -10, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0))
    thrust = 0.6
    for _ in range(500):
        plant.step(thrust, (0, 0, 0))
    a = P.gravity_m_s2 - thrust * P.max_thrust_n / P.mass_kg
    assert plant.x[5] == pytest.approx(a * 1.0, rel=1e-12)
    assert plant.x[2] == pytest.approx(-10 + 0.5 * a, rel=1e-12)


def test_free_fall_and_yaw_torque():
    plant = Quadrotor(P, DT, (0, 0, -50, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0))
    for _ in range(250):
        plant.step(0.0, (0.0, 0.0, 0.3))
    t = 0.5
    assert plant.x[5] == pytest.approx(P.gravity_m_s2 * t, rel=1e-12)
    psi_dd = 0.3 * P.max_torque_nm[2] / P.inertia_kgm2[2]
    assert plant.x[12] == pytest.approx(psi_dd * t, rel=1e-12)
    assert quat.yaw_of(plant.x[6:10]) == pytest.approx(psi_dd * t * t / 2, rel=1e-9)


def test_commands_are_clamped_to_the_actuator_range():
    a = Quadrotor(P, DT, (0, 0, -10, *[0] * 3, 1, 0, 0, 0, 0, 0, 0))
    b = Quadrotor(P, DT, (0, 0, -10, *[0] * 3, 1, 0, 0, 0, 0, 0, 0))
    a.step(3.0, (-5.0, 9.0, 2.0))
    b.step(1.0, (-1.0, 1.0, 1.0))
    assert a.x == b.x


def test_ground_contact_rest_lift_off_and_touch_down():
    plant = Quadrotor(P, DT)
    for _ in range(100):
        plant.step(P.hover_thrust, (0.2, 0, 0))  # weight not exceeded: stays put, torques do nothing
    assert plant.landed and plant.x[2] == 0.0 and plant.x[5] == 0.0 and plant.x[10] == 0.0
    plant.step(0.7, (0, 0, 0))
    assert not plant.landed and plant.x[2] < 0
    yaw = 0.4
    q = quat.from_euler(0.2, -0.1, yaw)
    plant.reset((1.0, 2.0, -0.5, 0.5, 0, 3.0, *q, 0.3, 0.2, 0.1))
    while not plant.landed:
        plant.step(0.0, (0, 0, 0))
        assert plant.x[2] <= 0.0  # never below the ground plane
    roll, pitch, psi = quat.to_euler(plant.x[6:10])
    assert plant.x[2] == 0.0 and plant.x[3:6] == (0.0, 0.0, 0.0) and plant.x[10:13] == (0.0, 0.0, 0.0)
    assert abs(roll) < 1e-12 and abs(pitch) < 1e-12 and abs(psi - quat.yaw_of(q)) < 0.2


def test_motor_lag_is_first_order_with_the_set_time_constant():
    p = VehicleParams(motor_tau_s=0.05)
    plant = Quadrotor(p, DT, (0, 0, -10, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0))
    for _ in range(25):  # one time constant
        plant.step(1.0, (1.0, 0, 0))
    assert plant.thrust_n == pytest.approx(p.max_thrust_n * (1 - math.exp(-1)), rel=1e-12)
    assert plant.torque_nm[0] == pytest.approx(p.max_torque_nm[0] * (1 - math.exp(-1)), rel=1e-12)


def test_linear_drag_gives_terminal_velocity_and_wind_drift():
    p = VehicleParams(drag_linear_n_s_m=2.0, wind_ned_m_s=(3.0, 0.0, 0.0))
    plant = Quadrotor(p, DT, (0, 0, -1e4, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0))
    for _ in range(10_000):  # 20 s = 20 time constants m/k
        plant.step(0.0, (0, 0, 0))
    assert plant.x[5] == pytest.approx(p.mass_kg * p.gravity_m_s2 / 2.0, rel=1e-6)
    assert plant.x[3] == pytest.approx(3.0, rel=1e-6)


def test_derivative_matches_the_equations_of_motion():
    x = (0, 0, -1, 1.0, -2.0, 0.5, *quat.from_euler(0.1, 0.2, 0.3), 0.4, -0.3, 0.2)
    d = derivative(x, 25.0, (0.1, -0.2, 0.05), P)
    b3 = quat.body_z(x[6:10])
    m = P.mass_kg
    assert d[0:3] == x[3:6]
    assert d[3:6] == pytest.approx(tuple(P.gravity_m_s2 * (k == 2) - 25.0 / m * b3[k] for k in range(3)))
    jx, jy, jz = P.inertia_kgm2
    wx, wy, wz = x[10:13]
    assert d[10] == pytest.approx((0.1 - (jz - jy) * wy * wz) / jx)
