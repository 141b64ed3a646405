"""Vehicle profiles: which plant, autopilot controllers, estimate and streams an engine runs.

* ``ideal`` (default): the seed's quadrotor (``dynamics.Quadrotor``), the stub's fast controllers at
  the physics rate, the true state (plus optional white noise) published and flown on.
* ``px4``: PX4 v1.14 SITL with SIH ``sihsim_quadx`` - the SIH plant with four lagging rotors behind
  PX4's control allocation (``sih``, ``allocation``), PX4's default multicopter controllers at PX4's
  4 ms loop (``px4_control``), an EKF2-like estimate flown on and published (``estimate``), PX4's
  parameters (MC_*, MPC_*, IMU_*, CA_ROTOR*, read-only SIH_*) and stream limits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from sitl_stub.allocation import SIHSIM_QUADX, Allocator
from sitl_stub.autopilot import Autopilot
from sitl_stub.preflight import Preflight
from sitl_stub.dynamics import Quadrotor
from sitl_stub.estimate import ErrorModel, Px4Estimator
from sitl_stub.params import VehicleParams
from sitl_stub.px4_control import make_controllers
from sitl_stub.px4params import PARAM_TYPE_INT32, Param, ParamTable, default_params
from sitl_stub.sih import SihQuadrotor
from sitl_stub.telemetry import Sensors

PX4_TICK_S = 0.004  # PX4 SITL with SIH: sensors, estimator and controllers every 4 ms
# Shortest stream intervals PX4 gives on request (s): ATTITUDE ~250 Hz, LOCAL_POSITION_NED 125 Hz,
# ATTITUDE_TARGET ~100 Hz; any other stream at most at the loop rate.
PX4_MIN_INTERVAL_S = {30: 0.004, 32: 0.008, 83: 0.010}

# PX4 v1.14 defaults (sihsim_quadx) that differ from or add to the stub's table.
PX4_DEFAULTS: dict[str, float] = {
    "MPC_THR_HOVER": 0.5, "MPC_THR_MIN": 0.12,
    "MC_ROLL_P": 6.5, "MC_PITCH_P": 6.5, "MC_YAW_P": 2.8,
    "MC_ROLLRATE_P": 0.15, "MC_ROLLRATE_I": 0.2, "MC_PITCHRATE_P": 0.15, "MC_PITCHRATE_I": 0.2,
    "MC_YAWRATE_P": 0.2, "MC_YAWRATE_I": 0.1,
}
PX4_EXTRA: tuple[tuple[str, float], ...] = (
    ("MC_YAW_WEIGHT", 0.4),
    ("MC_ROLLRATE_D", 0.003), ("MC_PITCHRATE_D", 0.003), ("MC_YAWRATE_D", 0.0),
    ("MC_ROLLRATE_FF", 0.0), ("MC_PITCHRATE_FF", 0.0), ("MC_YAWRATE_FF", 0.0),
    ("MC_ROLLRATE_K", 1.0), ("MC_PITCHRATE_K", 1.0), ("MC_YAWRATE_K", 1.0),
    ("MC_RR_INT_LIM", 0.3), ("MC_PR_INT_LIM", 0.3), ("MC_YR_INT_LIM", 0.3),
    ("MPC_Z_VEL_D_ACC", 0.0), ("MPC_THR_XY_MARG", 0.3), ("MPC_VELD_LP", 5.0),
    ("MPC_ACC_HOR", 3.0), ("MPC_ACC_HOR_MAX", 5.0), ("MPC_ACC_UP_MAX", 4.0), ("MPC_ACC_DOWN_MAX", 3.0),
    ("IMU_GYRO_CUTOFF", 40.0), ("IMU_DGYRO_CUTOFF", 30.0), ("NAV_MC_ALT_RAD", 0.8),
)


def px4_params(vehicle: VehicleParams, physics_rate_hz: float) -> list[Param]:
    """PX4's parameter list for the px4 profile: the stub's table with PX4's defaults, plus PX4-only
    parameters, the rotor geometry (CA_*) and SIH's plant parameters (read-only SIH_*)."""
    base = [Param(p.name, PX4_DEFAULTS.get(p.name, p.value), p.type, p.writable)
            for p in default_params(vehicle, physics_rate_hz)]
    extra = [Param(name, value) for name, value in PX4_EXTRA]
    ca = [Param("CA_ROTOR_COUNT", len(SIHSIM_QUADX), PARAM_TYPE_INT32, False)]
    for i, (px, py, km) in enumerate(SIHSIM_QUADX):
        ca += [Param(f"CA_ROTOR{i}_PX", px, writable=False), Param(f"CA_ROTOR{i}_PY", py, writable=False),
               Param(f"CA_ROTOR{i}_KM", km, writable=False)]
    rotor = vehicle.max_thrust_n / 4
    jx, jy, jz = vehicle.inertia_kgm2
    sih = [("SIH_MASS", vehicle.total_mass_kg), ("SIH_IXX", jx), ("SIH_IYY", jy), ("SIH_IZZ", jz),
           ("SIH_T_MAX", rotor), ("SIH_Q_MAX", vehicle.max_torque_nm[2] / 2),
           ("SIH_L_ROLL", vehicle.max_torque_nm[0] / (2 * rotor)), ("SIH_L_PITCH", vehicle.max_torque_nm[1] / (2 * rotor)),
           ("SIH_KDV", vehicle.drag_linear_n_s_m), ("SIH_KDW", vehicle.drag_angular_nm_s_rad),
           ("SIH_T_TAU", vehicle.motor_tau_s)]
    return base + extra + ca + [Param(n, v, writable=False) for n, v in sih]


@dataclass
class Parts:
    """What an engine runs: parameters, plant, autopilot, sensors/estimate and its loop period."""

    params: ParamTable
    plant: Quadrotor
    autopilot: Autopilot
    sensors: Any  # telemetry.Sensors or estimate.Px4Estimator (observe(x, t) -> Observation)
    control_steps: int  # physics steps per autopilot update
    estimates: bool  # the autopilot flies on sensors.control_state(x, t), not the truth
    min_interval_s: Mapping[int, float]
    periodic_attitude_target: bool  # ATTITUDE_TARGET reports the set-point in force, never echoes


def preflight_of(vehicle: VehicleParams) -> Preflight:
    """The pre-arm delay and battery drain of ``vehicle``."""
    return Preflight(vehicle.prearm_delay_s, vehicle.battery_drain_pct_per_min)


def build(vehicle: VehicleParams, seed: int, dt_s: float, physics_rate_hz: float,
          overrides: Mapping[str, float] | None) -> Parts:
    """The parts of ``vehicle.profile``."""
    g = vehicle.gravity_m_s2
    if vehicle.profile != "px4":
        params = ParamTable(default_params(vehicle, physics_rate_hz), overrides)
        return Parts(params, Quadrotor(vehicle, dt_s), Autopilot(params, g, dt_s, preflight=preflight_of(vehicle)),
                     Sensors(vehicle, seed),
                     1, False, {}, False)
    params = ParamTable(px4_params(vehicle, physics_rate_hz), overrides)
    ticks = int(round(PX4_TICK_S / dt_s))
    plant = SihQuadrotor(vehicle, dt_s, Allocator().motors, delay_steps=ticks)
    autopilot = Autopilot(params, g, PX4_TICK_S, controllers=make_controllers, preflight=preflight_of(vehicle))
    estimator = Px4Estimator(seed, PX4_TICK_S, ErrorModel(scale=vehicle.estimate_errors))
    return Parts(params, plant, autopilot, estimator, ticks, True, PX4_MIN_INTERVAL_S, True)
