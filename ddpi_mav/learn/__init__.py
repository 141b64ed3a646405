"""Data-driven, off-policy policy iteration for discounted optimal tracking (pure numpy/scipy, no I/O).

Public API: :class:`Trajectory`, :class:`PolynomialBasis`, :class:`PolicyIterationTrainer`,
:func:`discounted_lqr` (model-based reference), plus small helpers.
"""

from ddpi_mav.learn.basis import PolynomialBasis, linear_gain, quadratic_matrix
from ddpi_mav.learn.lqr import discounted_lqr, lambda_bound, tracking_system
from ddpi_mav.learn.trajectory import Trajectory
from ddpi_mav.learn.trainer import PolicyIterationTrainer

__all__ = [
    "PolicyIterationTrainer",
    "PolynomialBasis",
    "Trajectory",
    "discounted_lqr",
    "lambda_bound",
    "linear_gain",
    "quadratic_matrix",
    "tracking_system",
]
