import numpy as np
import pytest

from ddpi_mav.learn import PolynomialBasis, linear_gain, quadratic_matrix


def test_quadratic_basis_order_and_names_follow_the_seed():
    basis = PolynomialBasis(4, (2,))
    assert basis.n_features == 10
    assert basis.names() == ["x1^2", "x1*x2", "x1*x3", "x1*x4", "x2^2", "x2*x3", "x2*x4", "x3^2", "x3*x4", "x4^2"]
    assert basis.names(["e1", "e2", "xd1", "xd2"])[5] == "e2*xd1"


@pytest.mark.parametrize("n, degrees, count", [(4, (1, 2, 3), 34), (12, (2,), 78), (12, (1,), 12), (3, (0, 1), 4), (4, (2, 3, 4), 65)])
def test_feature_counts_are_all_monomials_of_the_degrees(n, degrees, count):
    basis = PolynomialBasis(n, degrees)
    assert basis.n_features == count
    assert basis.exponents.shape == (count, n)
    assert set(basis.exponents.sum(axis=1)) == set(degrees)
    assert len({tuple(r) for r in basis.exponents}) == count


@pytest.mark.parametrize("n_rows", [1, 5, 300])
def test_evaluate_equals_direct_products(n_rows):
    rng = np.random.default_rng(1)
    X = rng.normal(size=(n_rows, 4))
    basis = PolynomialBasis(4, (1, 2, 3))
    direct = np.array([[np.prod(x ** e) for e in basis.exponents] for x in X])
    np.testing.assert_allclose(basis(X), direct, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(basis.evaluate(X[0]), direct[0], rtol=1e-13)


def test_from_exponents_keeps_the_given_terms():
    exps = [[2, 0], [0, 3], [4, 0]]
    basis = PolynomialBasis.from_exponents(exps)
    assert basis.names(["a", "b"]) == ["a^2", "b^3", "a^4"]
    np.testing.assert_allclose(basis([[2.0, 3.0]]), [[4.0, 27.0, 16.0]])
    with pytest.raises(ValueError, match="repeated"):
        PolynomialBasis.from_exponents([[1, 0], [1, 0]])
    with pytest.raises(ValueError):
        PolynomialBasis.from_exponents([[-1, 0]])


def test_bad_arguments_raise():
    with pytest.raises(ValueError):
        PolynomialBasis(0, (2,))
    with pytest.raises(ValueError):
        PolynomialBasis(3, ())
    with pytest.raises(ValueError, match="3 columns"):
        PolynomialBasis(3, (2,))(np.zeros((4, 2)))


def test_quadratic_matrix_and_linear_gain_invert_the_weight_layout():
    rng = np.random.default_rng(2)
    M = rng.normal(size=(4, 4))
    P = M + M.T
    quad = PolynomialBasis(4, (2,))
    w = []
    for e in quad.exponents:
        i, j = np.repeat(np.arange(4), e)  # the two variable indices of the monomial
        w.append(P[i, j] * (1.0 if i == j else 2.0))
    w = np.array(w)
    X = rng.normal(size=(20, 4))
    np.testing.assert_allclose(quad(X) @ w, np.einsum("ni,ij,nj->n", X, P, X), rtol=1e-12)
    np.testing.assert_allclose(quadratic_matrix(quad, w), P, rtol=1e-14)
    lin = PolynomialBasis(4, (1, 2))
    W = rng.normal(size=(lin.n_features, 2))
    K = linear_gain(lin, W)
    np.testing.assert_allclose(K, -W[:4].T)
