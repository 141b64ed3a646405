"""Plant parameters of the simulated quadrotor (SI units), TOML loading and CLI overrides.

The defaults are the seed's vehicle (m = 2 kg, J = diag(5.1, 5.1, 10.2) 1e-3 kg m^2, l = 0.2 m).
Normalised MAVLink thrust 0..1 maps linearly onto ``max_thrust_n``; normalised torques -1..1
(SET_ACTUATOR_CONTROL_TARGET controls[0..2]) map linearly onto ``max_torque_nm``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from sitl_stub.cli_help import ListAction, add_alias, finite, format_value

GRAVITY_M_S2 = 9.80665

# Reference sensor-noise profile scaled by ``--noise LEVEL`` (1 = an EKF-like output).
NOISE_PROFILE = {"noise_pos_m": 0.01, "noise_vel_m_s": 0.02, "noise_att_rad": 0.002, "noise_rate_rad_s": 0.005}


# Plant of each vehicle profile (VehicleParams fields); "ideal" is the seed's vehicle (the defaults).
PROFILE_PLANTS: dict[str, dict[str, Any]] = {
    "ideal": {},
    # PX4 v1.14 SIH sihsim_quadx: SIH_MASS, SIH_IXX/IYY/IZZ, 4 x SIH_T_MAX 5 N, roll/pitch torque
    # 2 x SIH_L_ROLL x SIH_T_MAX, yaw 2 x SIH_Q_MAX, SIH_T_TAU, SIH_KDV, SIH_KDW
    "px4": {"mass_kg": 1.0, "inertia_kgm2": (0.025, 0.025, 0.030), "arm_length_m": 0.2, "max_thrust_n": 20.0,
            "max_torque_nm": (2.0, 2.0, 0.2), "motor_tau_s": 0.05, "drag_linear_n_s_m": 1.0,
            "drag_angular_nm_s_rad": 0.025, "prearm_delay_s": 5.0},
}


#: TOML keys spelled as the flags are (``--thrust-max-n``) -> the field they set
FLAG_KEYS = {"thrust_max_n": "max_thrust_n", "torque_max_nm": "max_torque_nm"}


class ConfigError(ValueError):
    """A bad parameter value or configuration file (the CLI prints it as one line, exit 2)."""


def _vec(value: Any, n: int, name: str) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in value)
    except TypeError as exc:
        raise ConfigError(f"{name} needs {n} numbers, got {value!r}") from exc
    if len(out) != n:
        raise ConfigError(f"{name} needs {n} numbers, got {len(out)}")
    return out


@dataclass(frozen=True)
class VehicleParams:
    """The plant: rigid-body quadrotor in NED/FRD. All fields SI; noise sigmas are 1-sigma Gaussian."""

    mass_kg: float = 2.0
    inertia_kgm2: tuple[float, float, float] = (5.1e-3, 5.1e-3, 10.2e-3)
    arm_length_m: float = 0.2
    max_thrust_n: float = 39.2
    max_torque_nm: tuple[float, float, float] = (0.5, 0.5, 0.1)
    motor_tau_s: float = 0.0
    drag_linear_n_s_m: float = 0.0
    drag_angular_nm_s_rad: float = 0.0
    payload_kg: float = 0.0
    noise_pos_m: float = 0.0
    noise_vel_m_s: float = 0.0
    noise_att_rad: float = 0.0
    noise_rate_rad_s: float = 0.0
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gravity_m_s2: float = GRAVITY_M_S2
    prearm_delay_s: float = 0.0  # autopilot: not ready to arm for this long after boot (s); negative = never
    battery_drain_pct_per_min: float = 0.0  # autopilot: battery drain while armed, % per minute
    estimate_errors: float = 1.0  # px4 profile: scale of the EKF2-like estimate errors and IMU noise (0 = exact estimates)
    profile: str = "ideal"  # vehicle and autopilot model: "ideal" (the seed's) or "px4" (PX4 v1.14 + SIH)

    def __post_init__(self) -> None:
        if self.profile not in PROFILE_PLANTS:
            raise ConfigError(f"unknown profile {self.profile!r} (choose from {', '.join(PROFILE_PLANTS)})")
        for name in ("inertia_kgm2", "max_torque_nm", "wind_ned_m_s"):
            object.__setattr__(self, name, _vec(getattr(self, name), 3, name))
        positive = ("mass_kg", "max_thrust_n", "gravity_m_s2")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if min(self.inertia_kgm2) <= 0 or min(self.max_torque_nm) <= 0:
            raise ConfigError(f"inertia and max torque must be > 0, got {self.inertia_kgm2}, {self.max_torque_nm}")
        non_negative = ("arm_length_m", "motor_tau_s", "drag_linear_n_s_m", "drag_angular_nm_s_rad", "payload_kg",
                        "noise_pos_m", "noise_vel_m_s", "noise_att_rad", "noise_rate_rad_s", "estimate_errors",
                        "battery_drain_pct_per_min")
        for name in non_negative:
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ConfigError(f"{name} must be >= 0, got {value}")

    @property
    def total_mass_kg(self) -> float:
        """Mass the physics uses: vehicle plus the undisclosed payload."""
        return self.mass_kg + self.payload_kg

    @property
    def hover_thrust(self) -> float:
        """Normalised thrust that balances gravity: (m + payload) g / max_thrust (0.500339... by default)."""
        return self.total_mass_kg * self.gravity_m_s2 / self.max_thrust_n

    def replace(self, **changes: Any) -> "VehicleParams":
        """A copy with some fields changed (validated)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ConfigError(f"unknown vehicle parameter(s): {', '.join(sorted(unknown))}")
        return dataclasses.replace(self, **changes)

    @classmethod
    def for_profile(cls, name: str) -> "VehicleParams":
        """The plant of profile ``name`` ("ideal" or "px4")."""
        if name not in PROFILE_PLANTS:
            raise ConfigError(f"unknown profile {name!r} (choose from {', '.join(PROFILE_PLANTS)})")
        return cls(**PROFILE_PLANTS[name], profile=name)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], base: "VehicleParams | None" = None) -> "VehicleParams":
        """Parameters from a dict of field names (e.g. a TOML table); ``noise`` = level of NOISE_PROFILE.

        A flag's name with ``_`` for ``-`` is a key too (``thrust_max_n`` for ``max_thrust_n``)."""
        data = {FLAG_KEYS.get(k, k): v for k, v in data.items()}
        if base is None and "profile" in data:
            base = cls.for_profile(str(data["profile"]))
        changes: dict[str, Any] = {}
        if "noise" in data:
            level = float(data.pop("noise"))
            changes.update({k: v * level for k, v in NOISE_PROFILE.items()})
        changes.update(data)
        return (base or cls()).replace(**changes)

    @classmethod
    def from_toml(cls, path: str | Path) -> "VehicleParams":
        """Read ``[vehicle]`` (or the top-level keys when there is no such table) of a TOML file."""
        doc = read_toml(path)
        table = doc.get("vehicle", {k: v for k, v in doc.items() if not isinstance(v, dict)})
        return cls.from_mapping(table)


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; ConfigError naming the file on any failure."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"cannot read config {path}: {exc}") from exc


# (flag, field, help) for every plant parameter; a 3-vector is a comma-separated list.
_FLAGS = (
    ("--mass-kg", "mass_kg", "vehicle mass the learner may know, kg"),
    ("--inertia-kgm2", "inertia_kgm2", "principal inertia IXX,IYY,IZZ, kg m^2"),
    ("--arm-length-m", "arm_length_m", "arm length, m (reported as SIM_ARM_L)"),
    ("--payload-kg", "payload_kg", "extra payload mass the learner is not told about, kg"),
    ("--thrust-max-n", "max_thrust_n", "total thrust at normalised thrust 1, N"),
    ("--torque-max-nm", "max_torque_nm", "torques R,P,Y at normalised control +-1, N m"),
    ("--motor-tau-s", "motor_tau_s", "first-order actuator time constant, s"),
    ("--drag-linear-n-s-m", "drag_linear_n_s_m", "linear drag on the air-relative velocity, N s/m"),
    ("--drag-angular-nm-s-rad", "drag_angular_nm_s_rad", "angular damping, N m s/rad"),
    ("--noise-pos-m", "noise_pos_m", "position noise sigma on the published states, m"),
    ("--noise-vel-m-s", "noise_vel_m_s", "velocity noise sigma, m/s"),
    ("--noise-att-rad", "noise_att_rad", "attitude noise sigma per Euler angle, rad"),
    ("--noise-rate-rad-s", "noise_rate_rad_s", "body-rate noise sigma, rad/s"),
    ("--wind-ned-m-s", "wind_ned_m_s", "wind N,E,D, m/s (acts through the linear drag)"),
    ("--gravity-m-s2", "gravity_m_s2", "gravity, m/s^2"),
    ("--prearm-delay-s", "prearm_delay_s", "time after boot until the pre-arm checks pass, simulated s (SYS_STATUS "
     "PREARM_CHECK health; ARM is TEMPORARILY_REJECTED with a 'Preflight Fail' STATUSTEXT before); negative = never"),
    ("--battery-drain-pct-per-min", "battery_drain_pct_per_min", "battery drain while armed, %% per simulated minute "
     "(BATTERY_STATUS and SYS_STATUS; the voltage falls with it)"),
    ("--estimate-errors", "estimate_errors", "--profile px4: scale factor of the estimator's errors (attitude and "
     "velocity biases, position wander) and IMU noise; 0 = the estimate is the true state"),
)
#: former spelling -> current flag (the former list syntax, three separate values, is accepted too)
FORMER_FLAGS = {"--max-thrust-n": "--thrust-max-n", "--max-torque-nm": "--torque-max-nm",
                "--drag-linear": "--drag-linear-n-s-m", "--drag-angular": "--drag-angular-nm-s-rad"}
_VECTORS = {"inertia_kgm2": "IXX,IYY,IZZ", "max_torque_nm": "R,P,Y", "wind_ned_m_s": "N,E,D"}


def _default_text(field: str) -> str:
    """``default 2 (--profile px4: 1)``: the ideal vehicle's value and the px4 profile's when it differs."""
    ideal, px4 = (getattr(VehicleParams.for_profile(p), field) for p in ("ideal", "px4"))
    text = f"default: {format_value(ideal)}"
    return text if px4 == ideal else f"{text} (--profile px4: {format_value(px4)})"


def add_vehicle_arguments(parser: argparse.ArgumentParser) -> None:
    """Add one flag per plant parameter (default: None = keep the TOML/profile value)."""
    group = parser.add_argument_group("vehicle (plant) parameters")
    actions = {}
    for flag, field, text in _FLAGS:
        kw: dict[str, Any] = ({"action": ListAction, "count": 3, "metavar": _VECTORS[field]} if field in _VECTORS
                              else {"type": finite, "metavar": "X"})
        actions[flag] = group.add_argument(flag, dest=field, default=None, help=f"{text}; {_default_text(field)}", **kw)
    for old, new in FORMER_FLAGS.items():
        add_alias(group, old, actions[new])
    group.add_argument("--profile", choices=tuple(PROFILE_PLANTS), default=None,
                       help="vehicle and autopilot: ideal (the seed's quadrotor, default) or px4 (PX4 v1.14 SITL "
                       "with SIH: its plant, controllers, estimates and streams); the other flags compose with it")
    group.add_argument("--noise", dest="noise", type=finite, default=None, metavar="LEVEL",
                       help="noise level, a factor scaling the profile "
                       + ", ".join(f"{k}={v}" for k, v in NOISE_PROFILE.items())
                       + " (the specific --noise-* flags win); default: 0 (none)")


def apply_vehicle_arguments(params: VehicleParams, args: argparse.Namespace) -> VehicleParams:
    """Override ``params`` with the flags given on the command line."""
    changes: dict[str, Any] = {}
    if getattr(args, "noise", None) is not None:
        changes.update({k: v * args.noise for k, v in NOISE_PROFILE.items()})
    for _flag, field, _text in _FLAGS:
        value = getattr(args, field, None)
        if value is not None:
            changes[field] = tuple(value) if isinstance(value, list) else value
    return params.replace(**changes) if changes else params
