"""PX4's multicopter control allocation for four rotors (pure, plain floats).

``ControlAllocationPseudoInverse`` with roll/pitch/yaw normalisation (``normalize_rpy``) followed by
``ControlAllocationSequentialDesaturation`` with airmode off, as PX4 v1.14 runs it for a quadrotor:
thrust is only ever reduced to unsaturate a motor, roll and pitch are then scaled back, yaw is mixed
last and gives way first. Inputs: collective thrust 0..1 and roll/pitch/yaw torque set-points
(normalised); output: four motor commands 0..1 in PX4's rotor order.
"""

from __future__ import annotations

import math

Rotor = tuple[float, float, float]  # (PX m forward, PY m right, KM moment ratio)
SIHSIM_QUADX: tuple[Rotor, ...] = ((0.15, 0.15, 0.05), (-0.15, -0.15, 0.05), (0.15, -0.15, -0.05),
                                   (-0.15, 0.15, -0.05))
YAW_HEADROOM = 0.15  # PX4 lets yaw use 15 % above the maximum output


def normalised_mix(rotors: tuple[Rotor, ...], ct: float = 6.5) -> tuple[tuple[float, float, float, float], ...]:
    """Per rotor (roll, pitch, yaw, thrust) mixing factors: pseudo-inverse of the effectiveness, normalised.

    Effectiveness of rotor i (thrust axis -z): roll -ct PY, pitch ct PX, yaw ct KM, thrust -ct.
    """
    import numpy as np  # init only

    eff = np.array([[-ct * py for _px, py, _km in rotors], [ct * px for px, _py, _km in rotors],
                    [ct * km for _px, _py, km in rotors], [-ct for _r in rotors]])
    mix = np.linalg.pinv(eff)  # (rotors, 4)
    n = len(rotors)
    rp = max(math.sqrt(float(mix[:, 0] @ mix[:, 0]) / (n / 2)), math.sqrt(float(mix[:, 1] @ mix[:, 1]) / (n / 2)))
    yaw = float(mix[:, 2].max())
    thrust = float(np.abs(mix[:, 3]).sum() / np.count_nonzero(np.abs(mix[:, 3]) > 1e-9))
    # thrust: PX4's thrust set-point is -z; with a positive collective the factor is +1 per rotor
    return tuple((float(r[0] / rp), float(r[1] / rp), float(r[2] / yaw), float(-r[3] / thrust)) for r in mix)


def _gain(vec: list[float], sp: list[float], hi: float) -> float:
    """PX4 computeDesaturationGain: shift along ``vec`` that removes as much saturation as possible."""
    k_min = k_max = 0.0
    for v, s in zip(vec, sp):
        if abs(v) < 1e-7:
            continue
        if s < 0.0:
            k = -s / v
            k_min, k_max = min(k_min, k), max(k_max, k)
        if s > hi:
            k = (hi - s) / v
            k_min, k_max = min(k_min, k), max(k_max, k)
    return k_min + k_max


def _desaturate(sp: list[float], vec: list[float], increase_only: bool = False, hi: float = 1.0) -> None:
    g = _gain(vec, sp, hi)
    if increase_only and g < 0.0:
        return
    for i in range(len(sp)):
        sp[i] += g * vec[i]
    g = 0.5 * _gain(vec, sp, hi)
    for i in range(len(sp)):
        sp[i] += g * vec[i]


class Allocator:
    """Collective thrust + normalised torques -> motor commands (airmode disabled), PX4 v1.14."""

    def __init__(self, rotors: tuple[Rotor, ...] = SIHSIM_QUADX) -> None:
        mix = normalised_mix(rotors)
        self.roll = [m[0] for m in mix]
        self.pitch = [m[1] for m in mix]
        self.yaw = [m[2] for m in mix]
        self.down = [-m[3] for m in mix]  # desaturation along -thrust: only ever reduces thrust

    def motors(self, thrust: float, torque: tuple[float, float, float]) -> list[float]:
        """Motor commands 0..1 for collective ``thrust`` (0..1) and ``torque`` (roll, pitch, yaw set-points)."""
        r, p, y = torque
        sp = [thrust + a * r + b * p + c * y for a, b, c in zip(self.roll, self.pitch, self.yaw)]
        if min(sp) >= 0.0 and max(sp) <= 1.0:
            return sp  # nothing saturates: every desaturation step below leaves the mix unchanged
        sp = [thrust + a * r + b * p for a, b in zip(self.roll, self.pitch)]
        _desaturate(sp, self.down, True)
        _desaturate(sp, self.roll)
        _desaturate(sp, self.pitch)
        for i in range(len(sp)):
            sp[i] += self.yaw[i] * y
        _desaturate(sp, self.yaw, hi=1.0 + YAW_HEADROOM)
        _desaturate(sp, self.down, True)
        return [0.0 if s < 0.0 else 1.0 if s > 1.0 else s for s in sp]
