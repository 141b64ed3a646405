"""Telemetry of the stub: observed (noisy) state and the MAVLink messages built from it (pure).

Every message built for a step carries that step's time (``time_boot_ms`` = round(t * 1000),
``time_usec`` = round(t * 1e6)): the time of the physics state it reports.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink2

from sitl_stub import quat
from sitl_stub.dynamics import State
from sitl_stub.params import VehicleParams

EARTH_RADIUS_M = 6378137.0
SENSORS = (mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | mavlink2.MAV_SYS_STATUS_SENSOR_GPS | mavlink2.MAV_SYS_STATUS_AHRS
           | mavlink2.MAV_SYS_STATUS_PREARM_CHECK)
BATTERY_MV = 16200


@dataclass(frozen=True)
class Home:
    """Geodetic origin of the local NED frame (PX4 SITL default: Zurich)."""

    lat_deg: float = 47.397742
    lon_deg: float = 8.545594
    alt_m: float = 488.0

    def geodetic(self, n: float, e: float, d: float) -> tuple[int, int, int]:
        """(lat degE7, lon degE7, alt mm AMSL) of a local NED point (flat earth)."""
        lat = self.lat_deg + math.degrees(n / EARTH_RADIUS_M)
        lon = self.lon_deg + math.degrees(e / (EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))))
        return int(round(lat * 1e7)), int(round(lon * 1e7)), int(round((self.alt_m - d) * 1000))

    def local(self, lat_e7: int, lon_e7: int) -> tuple[float, float]:
        """Local (north, east) metres of a degE7 position."""
        n = math.radians(lat_e7 * 1e-7 - self.lat_deg) * EARTH_RADIUS_M
        e = math.radians(lon_e7 * 1e-7 - self.lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))
        return n, e


@dataclass(frozen=True)
class Observation:
    """What the vehicle publishes for one step: state plus sensor noise."""

    t_s: float
    p_ned_m: tuple[float, float, float]
    v_ned_m_s: tuple[float, float, float]
    q_wxyz: quat.Quat
    euler_rad: tuple[float, float, float]
    omega_frd_rad_s: tuple[float, float, float]


class Sensors:
    """Adds seeded Gaussian noise (sigmas from VehicleParams) to the true state."""

    def __init__(self, params: VehicleParams, seed: int) -> None:
        self.params = params
        self._rng = random.Random(seed)

    def observe(self, x: State, t_s: float) -> Observation:
        p = self.params
        q = x[6:10]
        euler = quat.to_euler(q)  # type: ignore[arg-type]
        pos, vel, om = x[0:3], x[3:6], x[10:13]
        if p.noise_pos_m or p.noise_vel_m_s or p.noise_att_rad or p.noise_rate_rad_s:
            g = self._rng.gauss
            pos = tuple(v + g(0.0, p.noise_pos_m) for v in pos)
            vel = tuple(v + g(0.0, p.noise_vel_m_s) for v in vel)
            euler = tuple(v + g(0.0, p.noise_att_rad) for v in euler)  # type: ignore[assignment]
            om = tuple(v + g(0.0, p.noise_rate_rad_s) for v in om)
            q = quat.from_euler(*euler)
        return Observation(t_s, pos, vel, q, euler, om)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Status:
    """Autopilot facts the status messages need."""

    landed_state: int
    thrust: float
    unix_time_s: float
    prearm_ok: bool = True
    battery_pct: int = 100
    battery_mv: int = BATTERY_MV


def ms(t_s: float) -> int:
    return int(round(t_s * 1000.0)) & 0xFFFFFFFF


def us(t_s: float) -> int:
    return int(round(t_s * 1e6))


Builder = Callable[[mavlink2.MAVLink, Observation, Home, Status], object]


def _attitude(mav, o: Observation, _h: Home, _s: Status):
    return mav.attitude_encode(ms(o.t_s), *o.euler_rad, *o.omega_frd_rad_s)


def _attitude_quaternion(mav, o: Observation, _h: Home, _s: Status):
    return mav.attitude_quaternion_encode(ms(o.t_s), *o.q_wxyz, *o.omega_frd_rad_s)


def _local_position(mav, o: Observation, _h: Home, _s: Status):
    return mav.local_position_ned_encode(ms(o.t_s), *o.p_ned_m, *o.v_ned_m_s)


def _heading_cdeg(o: Observation) -> int:
    return int(round(math.degrees(o.euler_rad[2]) * 100)) % 36000


def _global_position(mav, o: Observation, h: Home, _s: Status):
    lat, lon, alt = h.geodetic(*o.p_ned_m)
    vn, ve, vd = (int(round(v * 100)) for v in o.v_ned_m_s)
    return mav.global_position_int_encode(ms(o.t_s), lat, lon, alt, int(round(-o.p_ned_m[2] * 1000)),
                                          vn, ve, vd, _heading_cdeg(o))


def _altitude(mav, o: Observation, h: Home, _s: Status):
    rel = -o.p_ned_m[2]
    return mav.altitude_encode(us(o.t_s), h.alt_m + rel, h.alt_m + rel, rel, rel, math.nan, rel)


def _vfr_hud(mav, o: Observation, h: Home, s: Status):
    speed = math.hypot(o.v_ned_m_s[0], o.v_ned_m_s[1])
    return mav.vfr_hud_encode(speed, speed, _heading_cdeg(o) // 100, int(round(s.thrust * 100)),
                              h.alt_m - o.p_ned_m[2], -o.v_ned_m_s[2])


def _sys_status(mav, _o: Observation, _h: Home, s: Status):
    health = SENSORS if s.prearm_ok else SENSORS & ~mavlink2.MAV_SYS_STATUS_PREARM_CHECK
    return mav.sys_status_encode(SENSORS, SENSORS, health, 200, s.battery_mv, -1, s.battery_pct, 0, 0, 0, 0, 0, 0)


def _extended_sys_state(mav, _o: Observation, _h: Home, s: Status):
    return mav.extended_sys_state_encode(mavlink2.MAV_VTOL_STATE_UNDEFINED, s.landed_state)


def _home_position(mav, o: Observation, h: Home, _s: Status):
    lat, lon, alt = h.geodetic(0.0, 0.0, 0.0)
    return mav.home_position_encode(lat, lon, alt, 0.0, 0.0, 0.0, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, us(o.t_s))


def _battery_status(mav, _o: Observation, _h: Home, s: Status):
    cells = [s.battery_mv] + [65535] * 9
    return mav.battery_status_encode(0, mavlink2.MAV_BATTERY_FUNCTION_ALL, mavlink2.MAV_BATTERY_TYPE_LIPO,
                                     32767, cells, -1, -1, -1, s.battery_pct)


def _system_time(mav, o: Observation, _h: Home, s: Status):
    return mav.system_time_encode(int(s.unix_time_s * 1e6), ms(o.t_s))


# message id -> (default rate Hz as PX4's ONBOARD link, builder). 83/85/140 are built by the engine.
STREAMS: dict[int, tuple[float, Builder]] = {
    mavlink2.MAVLINK_MSG_ID_SYS_STATUS: (5.0, _sys_status),
    mavlink2.MAVLINK_MSG_ID_SYSTEM_TIME: (1.0, _system_time),
    mavlink2.MAVLINK_MSG_ID_ATTITUDE: (100.0, _attitude),
    mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: (50.0, _attitude_quaternion),
    mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED: (30.0, _local_position),
    mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: (50.0, _global_position),
    mavlink2.MAVLINK_MSG_ID_ALTITUDE: (10.0, _altitude),
    mavlink2.MAVLINK_MSG_ID_VFR_HUD: (10.0, _vfr_hud),
    mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: (5.0, _extended_sys_state),
    mavlink2.MAVLINK_MSG_ID_HOME_POSITION: (0.5, _home_position),
    mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS: (0.5, _battery_status),
}
