"""Polynomial bases for the critic ``V = w' phi(X)`` and the actor ``u = W' psi(X)``.

A :class:`PolynomialBasis` holds every monomial of the requested total degrees in a fixed,
documented order (by degree, then ``itertools.combinations_with_replacement`` order: for two
variables of degree 2 that is ``x1^2, x1*x2, x2^2``), or an explicit exponent matrix.
Evaluation builds each monomial as a lower-degree monomial times one variable, so a batch of
``N`` states costs one multiplication per feature and sample.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from itertools import combinations_with_replacement

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _monomial_exponents(n_vars: int, degrees: Iterable[int]) -> IntArray:
    rows: list[np.ndarray] = []
    for degree in degrees:
        for combo in combinations_with_replacement(range(n_vars), degree):
            row = np.zeros(n_vars, dtype=np.int64)
            np.add.at(row, list(combo), 1)
            rows.append(row)
    return np.array(rows, dtype=np.int64).reshape(len(rows), n_vars)


def _term_name(exponent: np.ndarray, var_names: Sequence[str]) -> str:
    parts = [name if p == 1 else f"{name}^{p}" for name, p in zip(var_names, exponent) if p > 0]
    return "*".join(parts) if parts else "1"


class PolynomialBasis:
    """All monomials of the given total degrees in ``n_vars`` variables.

    Parameters
    ----------
    n_vars : int
        Number of variables (the augmented state size).
    degrees : iterable of int
        Total degrees to include, e.g. ``(2,)`` quadratic, ``(1,)`` linear, ``(1, 2, 3)``.
        Degree 0 adds the constant term.

    Attributes
    ----------
    exponents : ndarray (n_features, n_vars) of int
        ``feature f = prod_j X_j ** exponents[f, j]``.
    n_features : int
    """

    def __init__(self, n_vars: int, degrees: Iterable[int] = (2,)) -> None:
        n_vars = int(n_vars)
        degrees = tuple(int(d) for d in degrees)
        if n_vars < 1:
            raise ValueError(f"n_vars must be >= 1, got {n_vars}")
        if not degrees or min(degrees) < 0 or len(set(degrees)) != len(degrees):
            raise ValueError(f"degrees must be distinct non-negative integers, got {degrees}")
        self.n_vars = n_vars
        self.degrees = degrees
        self._set_exponents(_monomial_exponents(n_vars, degrees))

    @classmethod
    def from_exponents(cls, exponents: ArrayLike) -> PolynomialBasis:
        """A basis with an explicit exponent matrix (n_features, n_vars), e.g. the seed's 18-term critic."""
        e = np.asarray(exponents)
        if e.ndim != 2 or e.shape[0] < 1 or e.shape[1] < 1:
            raise ValueError(f"exponents must be a non-empty 2-D array, got shape {e.shape}")
        if not np.all(e == np.round(e)) or np.any(e < 0):
            raise ValueError("exponents must be non-negative integers")
        e = e.astype(np.int64)
        if len({tuple(r) for r in e}) != len(e):
            raise ValueError("exponents contain a repeated monomial")
        basis = cls.__new__(cls)
        basis.n_vars = e.shape[1]
        basis.degrees = tuple(sorted({int(d) for d in e.sum(axis=1)}))
        basis._set_exponents(e)
        return basis

    def _set_exponents(self, exponents: IntArray) -> None:
        self.exponents = exponents
        self.exponents.setflags(write=False)
        self.n_features = exponents.shape[0]
        self._plan = self._build_plan(exponents)
        self._row_of = {tuple(row): f for f, row in enumerate(exponents.tolist())}

    @staticmethod
    def _build_plan(exponents: IntArray) -> list[tuple[tuple[int, ...], tuple[int, ...], int]]:
        """Evaluation plan: (monomial key, parent monomial key, variable) in increasing degree order.

        Every monomial of degree d is a monomial of degree d-1 times one variable; the chain of
        parents is evaluated once even if a parent is not itself a feature.
        """
        plan: list[tuple[tuple[int, ...], tuple[int, ...], int]] = []
        known: set[tuple[int, ...]] = {tuple([0] * exponents.shape[1])}
        needed = sorted({tuple(r) for r in exponents.tolist()}, key=sum)
        for target in needed:
            chain = []
            current = list(target)
            while tuple(current) not in known:
                var = max(j for j, p in enumerate(current) if p > 0)
                parent = current.copy()
                parent[var] -= 1
                chain.append((tuple(current), tuple(parent), var))
                current = parent
            for key, parent, var in reversed(chain):
                plan.append((key, parent, var))
                known.add(key)
        return plan

    def names(self, var_names: Sequence[str] | None = None) -> list[str]:
        """Human-readable term names, e.g. ``['x1^2', 'x1*x2', ...]``."""
        if var_names is None:
            var_names = [f"x{j + 1}" for j in range(self.n_vars)]
        if len(var_names) != self.n_vars:
            raise ValueError(f"need {self.n_vars} variable names, got {len(var_names)}")
        return [_term_name(e, var_names) for e in self.exponents]

    def evaluate(self, X: ArrayLike) -> FloatArray:
        """Features of a batch of states: X (N, n_vars) or (n_vars,) -> (N, n_features) or (n_features,)."""
        X = np.asarray(X, dtype=float)
        single = X.ndim == 1
        X2 = X.reshape(1, -1) if single else X
        if X2.ndim != 2 or X2.shape[1] != self.n_vars:
            raise ValueError(f"expected states with {self.n_vars} columns, got shape {X.shape}")
        if X2.shape[0] <= 16:  # a few states (closed-loop simulation, control): one vectorised power
            out = np.prod(X2[:, None, :] ** self.exponents[None, :, :], axis=2)
            return out[0] if single else out
        return self._products(np.ascontiguousarray(X2.T)).T  # (N, n_features) view, Fortran-ordered

    def _products(self, cols: FloatArray) -> FloatArray:
        """Features as rows (n_features, N) from the variables as rows (n_vars, N), one product per feature."""
        out = np.empty((self.n_features, cols.shape[1]))
        one = tuple([0] * self.n_vars)
        values: dict[tuple[int, ...], FloatArray] = {}
        for key, parent, var in self._plan:
            f = self._row_of.get(key)
            if parent == one and f is None:  # a variable that is only a factor: no copy
                values[key] = cols[var]
                continue
            dest = out[f] if f is not None else np.empty(cols.shape[1])
            if parent == one:
                dest[...] = cols[var]
            else:
                np.multiply(values[parent], cols[var], out=dest)
            values[key] = dest
        if one in self._row_of:
            out[self._row_of[one]] = 1.0
        return out

    __call__ = evaluate

    def __repr__(self) -> str:
        return f"PolynomialBasis(n_vars={self.n_vars}, degrees={self.degrees}, n_features={self.n_features})"


def quadratic_matrix(basis: PolynomialBasis, weights: ArrayLike) -> FloatArray:
    """Symmetric ``P`` (n_vars, n_vars) with ``X' P X`` = the degree-2 part of ``weights' basis(X)``."""
    w = np.asarray(weights, dtype=float).reshape(-1)
    if w.shape[0] != basis.n_features:
        raise ValueError(f"expected {basis.n_features} weights, got {w.shape[0]}")
    P = np.zeros((basis.n_vars, basis.n_vars))
    for weight, row in zip(w, basis.exponents):
        if row.sum() != 2:
            continue
        idx = np.flatnonzero(row)
        if idx.size == 1:
            P[idx[0], idx[0]] = weight
        else:
            P[idx[0], idx[1]] = P[idx[1], idx[0]] = weight / 2.0
    return P


def linear_gain(basis: PolynomialBasis, weights: ArrayLike) -> FloatArray:
    """Gain ``K`` (m, n_vars) of the degree-1 part of ``u = W' basis(X)``, written ``u = -K X``."""
    W = np.asarray(weights, dtype=float)
    W = W.reshape(basis.n_features, -1)
    K = np.zeros((W.shape[1], basis.n_vars))
    for row_w, row in zip(W, basis.exponents):
        if row.sum() == 1:
            K[:, int(np.flatnonzero(row)[0])] = -row_w
    return K
