"""The PX4-style parameter table served over the PARAM protocol (pure: values in, values out).

Autopilot parameters (PX4 names and meanings) are writable; the plant's ``SIM_*`` parameters are
read-only reports of the simulated vehicle. Defaults of the controller gains are tuned for the
configured vehicle (they scale with its inertia and torque limits), as a PX4 user would tune them.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Iterator, Mapping

from sitl_stub.params import ConfigError, VehicleParams

PARAM_TYPE_INT32 = 6  # MAV_PARAM_TYPE_INT32
PARAM_TYPE_REAL32 = 9  # MAV_PARAM_TYPE_REAL32

# Closed-loop design of the onboard attitude controller (physical units, used for the defaults).
ATT_P_1_S = (30.0, 30.0, 5.0)  # attitude error -> rate set-point (rad/s per rad)
RATE_BW_RAD_S = (150.0, 150.0, 30.0)  # rate error -> angular acceleration (rad/s^2 per rad/s)
RATE_I_RAD_S2 = (15.0, 15.0, 6.0)  # integral of the rate error -> angular acceleration


@dataclass(frozen=True)
class Param:
    """One parameter as the PARAM protocol shows it."""

    name: str
    value: float
    type: int = PARAM_TYPE_REAL32
    writable: bool = True

    def wire_value(self) -> float:
        """The float carried in PARAM_VALUE: REAL32 as is, INT32 bytewise (PX4 convention)."""
        if self.type == PARAM_TYPE_INT32:
            return struct.unpack("<f", struct.pack("<i", int(self.value)))[0]
        return float(self.value)


def decode_wire_value(value: float, param_type: int) -> float:
    """Inverse of ``Param.wire_value`` for a received PARAM_SET."""
    if param_type in (1, 2, 3, 4, 5, 6):  # integer types, bytewise in the float field
        return float(struct.unpack("<i", struct.pack("<f", value))[0])
    return float(value)


def default_params(vehicle: VehicleParams, physics_rate_hz: float = 500.0) -> list[Param]:
    """The parameter list, in PARAM index order."""
    jx, jy, jz = vehicle.inertia_kgm2
    tx, ty, tz = vehicle.max_torque_nm
    norm = (jx / tx, jy / ty, jz / tz)  # normalised torque per rad/s^2
    i = PARAM_TYPE_INT32
    autopilot = [
        Param("MAV_SYS_ID", 1, i), Param("MAV_COMP_ID", 1, i), Param("MAV_TYPE", 2, i),
        Param("SYS_AUTOSTART", 10040, i),
        Param("MIS_TAKEOFF_ALT", 2.5), Param("COM_OF_LOSS_T", 1.0), Param("COM_OBL_RC_ACT", 0, i),
        Param("COM_DISARM_PRFLT", 10.0), Param("COM_DISARM_LAND", 2.0),
        Param("MPC_THR_HOVER", vehicle.hover_thrust), Param("MPC_THR_MIN", 0.08), Param("MPC_THR_MAX", 1.0),
        Param("MPC_TILTMAX_AIR", 45.0), Param("MPC_TKO_SPEED", 1.5), Param("MPC_LAND_SPEED", 0.7),
        Param("MPC_XY_P", 0.95), Param("MPC_Z_P", 1.0),
        Param("MPC_XY_VEL_P_ACC", 1.8), Param("MPC_XY_VEL_I_ACC", 0.4), Param("MPC_XY_VEL_D_ACC", 0.2),
        Param("MPC_Z_VEL_P_ACC", 4.0), Param("MPC_Z_VEL_I_ACC", 2.0),
        Param("MPC_XY_VEL_MAX", 12.0), Param("MPC_Z_VEL_MAX_UP", 3.0), Param("MPC_Z_VEL_MAX_DN", 1.5),
        Param("MPC_XY_CRUISE", 5.0), Param("MPC_ACC_HOR", 3.0), Param("MPC_Z_V_AUTO_UP", 3.0),
        Param("MPC_Z_V_AUTO_DN", 1.5), Param("MPC_LAND_ALT1", 10.0), Param("MPC_LAND_ALT2", 5.0),
        Param("NAV_ACC_RAD", 2.0), Param("RTL_RETURN_ALT", 60.0),
        Param("RTL_MIN_DIST", 10.0), Param("RTL_CONE_ANG", 45, i),
        Param("MC_ROLL_P", ATT_P_1_S[0]), Param("MC_PITCH_P", ATT_P_1_S[1]), Param("MC_YAW_P", ATT_P_1_S[2]),
        Param("MC_ROLLRATE_MAX", 220.0), Param("MC_PITCHRATE_MAX", 220.0), Param("MC_YAWRATE_MAX", 200.0),
    ]
    for axis, name in enumerate(("ROLL", "PITCH", "YAW")):
        autopilot.append(Param(f"MC_{name}RATE_P", RATE_BW_RAD_S[axis] * norm[axis]))
        autopilot.append(Param(f"MC_{name}RATE_I", RATE_I_RAD_S2[axis] * norm[axis]))
    v = vehicle
    sim = [
        ("SIM_MASS", v.mass_kg), ("SIM_PAYLOAD", v.payload_kg), ("SIM_IXX", jx), ("SIM_IYY", jy), ("SIM_IZZ", jz),
        ("SIM_ARM_L", v.arm_length_m), ("SIM_T_MAX", v.max_thrust_n), ("SIM_Q_MAX_R", tx), ("SIM_Q_MAX_P", ty),
        ("SIM_Q_MAX_Y", tz), ("SIM_T_TAU", v.motor_tau_s), ("SIM_KDV", v.drag_linear_n_s_m),
        ("SIM_KDW", v.drag_angular_nm_s_rad), ("SIM_WIND_N", v.wind_ned_m_s[0]), ("SIM_WIND_E", v.wind_ned_m_s[1]),
        ("SIM_WIND_D", v.wind_ned_m_s[2]), ("SIM_NOISE_POS", v.noise_pos_m), ("SIM_NOISE_VEL", v.noise_vel_m_s),
        ("SIM_NOISE_ATT", v.noise_att_rad), ("SIM_NOISE_RATE", v.noise_rate_rad_s), ("SIM_G", v.gravity_m_s2),
        ("SIM_RATE_HZ", physics_rate_hz),
    ]
    return autopilot + [Param(name, value, writable=False) for name, value in sim]


class ParamTable:
    """Ordered parameters with lookup by name or index; ``version`` counts accepted changes."""

    def __init__(self, params: list[Param], overrides: Mapping[str, float] | None = None) -> None:
        self._params = list(params)
        self._index = {p.name: k for k, p in enumerate(self._params)}
        self.version = 0
        for name, value in (overrides or {}).items():
            if name not in self._index:
                raise ConfigError(f"unknown parameter {name!r}")
            if self.set(name, value) is None:
                raise ConfigError(f"parameter {name} is read-only or the value {value!r} is invalid")

    def __len__(self) -> int:
        return len(self._params)

    def __iter__(self) -> Iterator[Param]:
        return iter(self._params)

    def __getitem__(self, name: str) -> float:
        return self._params[self._index[name]].value

    def index(self, name: str) -> int | None:
        """Index of ``name`` or None."""
        return self._index.get(name)

    def at(self, index: int) -> Param | None:
        """Parameter at ``index`` or None."""
        return self._params[index] if 0 <= index < len(self._params) else None

    def get(self, name: str) -> Param | None:
        """Parameter called ``name`` or None."""
        k = self._index.get(name)
        return None if k is None else self._params[k]

    def set(self, name: str, value: float) -> Param | None:
        """Set a writable parameter; returns the stored Param, or None if unknown/read-only/not finite."""
        k = self._index.get(name)
        if k is None or not self._params[k].writable or not math.isfinite(float(value)):
            return None
        old = self._params[k]
        stored = float(round(value)) if old.type == PARAM_TYPE_INT32 else float(value)
        self._params[k] = Param(old.name, stored, old.type, old.writable)
        self.version += 1
        return self._params[k]
