"""What a loop's approximators contain (ddpi_mav.training.approximators): variables, monomials, the initial actor."""

import numpy as np

from ddpi_mav.learn import PolynomialBasis
from ddpi_mav.training import approximators


def test_active_variables_drop_translation_and_constant_references():
    X = np.random.default_rng(2).normal(size=(50, 12))
    X[:, 11] = -0.8  # constant climb rate
    active, excluded = approximators.active_variables("position", X)
    assert active == [0, 1, 2, 3, 4, 5, 7, 9]
    assert set(excluded) == {"pn_d", "pe_d", "pd_d", "vd_d"} and "constant" in excluded["vd_d"]
    active, excluded = approximators.active_variables("attitude", X, (4, 5, 10, 11))
    assert active == [4, 5, 10] and list(excluded) == ["psidot_d"]


def test_basis_exponents_embed_the_core_basis_and_pd_weights_sit_on_errors():
    E = approximators.basis_exponents([1, 4, 7], (1, 2), 12)
    sub = PolynomialBasis(3, (1, 2)).exponents
    np.testing.assert_array_equal(E[:, [1, 4, 7]], sub)
    assert E[:, [0, 2, 3, 5, 6, 8, 9, 10, 11]].sum() == 0
    act = approximators.basis_exponents(list(range(12)), (1,), 12)
    W = approximators.pd_initial_weights(act, [1, 2, 3], [4, 5, 6], (0, 1, 2))
    X = np.zeros(12)
    X[[0, 1, 2, 3, 4, 5]] = 1.0
    np.testing.assert_allclose(X @ W, [-5, -7, -9])
    W2 = approximators.pd_initial_weights(act, [1, 2, 3], [4, 5, 6], (2,))
    np.testing.assert_allclose(X @ W2, [-9])
