"""Model-based yardstick: the discounted-ARE laws of the same loops from the stub's TRUE parameters.

The learner never uses this module. It answers "what should the learned feedback gains be?"
where a model is known (the stub), for ``ddpi-mav train --compare-stub`` and the tools:

- position loop, ``u_p`` in m/s^2: per NED axis ``pdd = u_p - (c / m) v`` (``c`` the stub's
  linear drag, zero by default), so the gains do not depend on mass or thrust;
- attitude loop, linearised at hover in Euler angles: ``angle_dd = b u - (k_w / J) angle_d``
  with ``b = max_torque / J`` per axis (normalised torque input).

Both are solved with :func:`ddpi_mav.learn.discounted_lqr` (``A - lambda/2 I``), exactly what
policy iteration converges to on exact data.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ddpi_mav.learn import discounted_lqr, lambda_bound, tracking_system
from ddpi_mav.quad.loop_settings import LoopSettings

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LoopModel:
    """Linear model ``xdot = A x + B u`` of one loop (6 states, 3 inputs) in the loop-state order."""

    loop: str
    A: FloatArray
    B: FloatArray


@dataclass(frozen=True)
class ModelLaw:
    """Model-based discounted-LQR feedback ``u = -K e``: ``K`` (3, 6), ``P`` (6, 6), closed-loop poles (6,)."""

    loop: str
    K: FloatArray
    P: FloatArray
    poles: NDArray[np.complex128]

    def describe(self) -> dict[str, Any]:
        return {"K": self.K.tolist(), "poles_rad_s": [[float(p.real), float(p.imag)] for p in self.poles]}


def _axes(a_rate: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[FloatArray, FloatArray]:
    """Three decoupled axes ``[value, rate]``: ``value_dot = rate``, ``rate_dot = -a rate + b u``."""
    A, B = np.zeros((6, 6)), np.zeros((6, 3))
    for i in range(3):
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i + 1] = -a_rate[i]
        B[2 * i + 1, i] = b[i]
    return A, B


def position_model(params: Any = None) -> LoopModel:
    """Position loop of a vehicle (``sitl_stub.params.VehicleParams``; None = no drag)."""
    c = 0.0 if params is None else params.drag_linear_n_s_m / params.total_mass_kg
    A, B = _axes((c, c, c), (1.0, 1.0, 1.0))
    return LoopModel("position", A, B)


def attitude_model(params: Any) -> LoopModel:
    """Attitude loop linearised at hover: ``b_i = max_torque_i / J_i``, damping ``k_w / J_i``."""
    J = np.asarray(params.inertia_kgm2, float)
    b = np.asarray(params.max_torque_nm, float) / J
    damping = params.drag_angular_nm_s_rad / J
    A, B = _axes(tuple(damping), tuple(b))
    return LoopModel("attitude", A, B)


def model_law(model: LoopModel, settings: LoopSettings) -> ModelLaw:
    """The discounted-ARE feedback law of ``model`` under ``settings`` (Q_e, R, lambda)."""
    K, P = discounted_lqr(model.A, model.B, settings.Q_matrix(), settings.R_matrix(), settings.discount)
    return ModelLaw(model.loop, K, P, np.linalg.eigvals(model.A - model.B @ K))


def tracking_gains(model: LoopModel, A_d: FloatArray, settings: LoopSettings) -> FloatArray:
    """Gain (3, 12) on ``X = [e; x_d]`` of the augmented problem with exosystem ``x_d dot = A_d x_d``."""
    A, B, Q = tracking_system(model.A, model.B, A_d, settings.Q_matrix())
    K, _ = discounted_lqr(A, B, Q, settings.R_matrix(), settings.discount)
    return K


def spiral_exosystem(rate_rad_s: float) -> FloatArray:
    """``A_d`` (6, 6) of the spiral/circle in the loop-state order (horizontal circle, constant climb)."""
    w = float(rate_rad_s)
    A_d = np.zeros((6, 6))
    A_d[0, 1] = A_d[2, 3] = A_d[4, 5] = 1.0
    A_d[1, 0] = A_d[3, 2] = -w * w
    return A_d


def relative_error(K: FloatArray, K_ref: FloatArray) -> float:
    """``||K - K_ref||_F / ||K_ref||_F``."""
    return float(np.linalg.norm(np.asarray(K) - K_ref) / np.linalg.norm(K_ref))


def compare(loop: str, K_learned: FloatArray, params: Any, settings: LoopSettings) -> dict[str, Any]:
    """Learned vs model-based feedback gains of one loop: both gains, relative error, model poles."""
    model = position_model(params) if loop == "position" else attitude_model(params)
    law = model_law(model, settings)
    bound = lambda_bound(model.B, settings.R_matrix(), settings.Q_matrix())
    return {"K_learned": np.asarray(K_learned).tolist(), "K_model": law.K.tolist(),
            "relative_error": relative_error(K_learned, law.K), "model_poles_rad_s": law.describe()["poles_rad_s"],
            "lambda": settings.discount, "lambda_bound": bound}
