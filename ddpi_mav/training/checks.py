"""What a trained loop must show before its law is kept: exploration, convergence, a positive value, data.

Each check raises :class:`~ddpi_mav.errors.InsufficientExcitationError` (or DataError) with a one-line
reason and the remedy; nothing here fits anything (model-free: the data, not a model, are judged).
"""

from __future__ import annotations

import numpy as np

from ddpi_mav.errors import DataError, InsufficientExcitationError
from ddpi_mav.learn import PolicyIterationTrainer, PolynomialBasis, quadratic_matrix
from ddpi_mav.quad.loop_settings import LoopSettings

#: relative tolerance on a negative eigenvalue of the learned value's error block (numerical noise is ~1e-5)
VALUE_PD_RTOL = 1e-3
#: an input whose unexplained fraction after the best linear fit on the state is below this is not
#: explored: with an attitude lag the realised input is never exactly a function of the state, so
#: the core's 1e-6 test passes on data without exploration (measured: 1e-4..6e-3 without, 0.2..0.9 with)
MIN_EXCITATION = 1e-2
#: a loop needs at least this much tracking data (s of vehicle time, all logs together)
MIN_TRAIN_S = 5.0
#: what to do when the data do not determine the law (measured on the PX4 SIH logs: 0.06 m/s^2 RMS of
#: exploration per axis over 60 s is refused, 1.2 m/s^2 over 120 s converges; docs/autopilot_loop.md)
EXPLORATION_HINT = ("the exploration is too small against the estimate errors: collect longer or with a larger "
                    "--explore-pos-amp-m-s2")


def check_fit(trainer: PolicyIterationTrainer, inputs: list[str], settings: LoopSettings, prefix: str) -> None:
    """InsufficientExcitationError for inputs that are (nearly) functions of the state, or no convergence."""
    diag = trainer.diagnostics_
    ratios = np.atleast_1d(np.asarray(diag["excitation"], float))
    low = [f"{name} {r:.1e}" for name, r in zip(inputs, ratios) if r < MIN_EXCITATION]
    if low:
        raise InsufficientExcitationError(
            f"{prefix}too little exploration: the realised input is a linear function of the state up to a fraction "
            f"({', '.join(low)}) below {MIN_EXCITATION:g}; collect with exploration (--explore-*-amp)")
    if not trainer.converged_ and not settings.keep_unconverged:
        last = trainer.history_[-1]["weight_change"]
        raise InsufficientExcitationError(
            f"{prefix}policy iteration did not converge in {trainer.n_iter_} iterations (last relative weight change "
            f"{last:.1e} > {settings.tol:g}; rank {diag['rank']} of {diag['unknowns']}, condition {diag['condition']:.1e}); "
            "more or more varied data, or --keep-unconverged to write it anyway")


ATTITUDE_HINT = "for the attitude loop: collect with smaller --explore-pos-amp-m-s2, see ddpi-mav train --help"


def check_value(crit: np.ndarray, weights: np.ndarray, error_vars: list[int], names: list[str], prefix: str,
                 hint: str = ATTITUDE_HINT) -> None:
    """The learned cost-to-go must be positive definite in the tracking error (it integrates X'QX + u'Ru >= 0).

    A clearly negative eigenvalue means the iteration left the stabilising solution (data that do not
    follow the loop's model, e.g. a strongly driven attitude reference): refuse the law, model-free.
    """
    P = quadratic_matrix(PolynomialBasis.from_exponents(crit), weights)[np.ix_(error_vars, error_vars)]
    ev = np.linalg.eigvalsh(0.5 * (P + P.T))
    if ev[0] < -VALUE_PD_RTOL * max(float(np.abs(ev).max()), 1e-300):
        raise InsufficientExcitationError(
            f"{prefix}the learned value is not positive definite in the error ({', '.join(names)}): eigenvalues "
            f"{', '.join(f'{e:.3g}' for e in ev)}; the iteration left the stabilising solution, so the data do not support "
            f"this loop ({hint})")


def check_enough(loop: str, times: list[np.ndarray]) -> None:
    """DataError when the tracking data of all logs together (``times``: per segment, s) are shorter than :data:`MIN_TRAIN_S`."""
    total = sum(float(t[-1] - t[0]) for t in times)
    if total < MIN_TRAIN_S:
        raise DataError(f"too short: {total:.1f} s of tracking data in OFFBOARD (needs at least "
                                f"{MIN_TRAIN_S:g} s)")
