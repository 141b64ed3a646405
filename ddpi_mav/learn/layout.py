"""Columns of the window-moment matrix and the map from them to each iteration's least squares (ALGORITHM §2).

With ``u_i = W_i' psi`` every row of the policy-iteration least-squares problem is a fixed
linear combination of window moments that do not depend on the iteration (nor on lambda, Q)::

    dphi_k = phi(X(t_k+w)) - phi(X(t_k))                        (l_phi)
    mono_k = int mu(X)   for the distinct monomials mu among phi, psi_a psi_b and X'QX
    N_k    = int psi u'  (u held: kron(u_j, int psi) per interval, exact)

(and, for a callable initial policy ``u_0``, ``int psi u_0'`` and ``int u_0' R u_0``).
:class:`MomentLayout` says where each moment sits in a row and builds, for actor weights ``W``,
the matrix ``T`` with ``[Lambda | Upsilon] = M @ T``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from ddpi_mav.learn.basis import PolynomialBasis

FloatArray = NDArray[np.float64]


def _first_occurrence_unique(rows: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Distinct rows in order of first occurrence and, per input row, the index of its distinct row."""
    _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    position = np.empty_like(order)
    position[order] = np.arange(order.size)
    return rows[first[order]], position[inverse.reshape(-1)]


@dataclass(frozen=True, eq=False)
class MomentLayout:
    """Columns of the moment matrix and how each iteration's least-squares problem is built from them.

    Columns: ``dphi`` (critic differences over the window), ``mono`` (window integrals of the
    distinct monomials among ``phi``, ``psi_a psi_b`` and ``X'QX``), ``N`` (``int psi u'``, row-major
    (l_psi, m)), ``dur`` (window duration, s) and, for a callable initial policy, ``N0``
    (``int psi u_0'``) and ``r0`` (``int u_0'Ru_0``). The first ``l_phi`` monomials are the critic's
    terms in the critic's order (``phi_index`` is ``0..l_phi-1``).
    """

    l_phi: int
    l_psi: int
    m: int
    with_u0: bool
    monomials: PolynomialBasis
    phi_index: NDArray[np.int64]  # (l_phi,) monomial column of each critic term
    pair_index: NDArray[np.int64]  # (l_psi, l_psi) monomial column of psi_a psi_b
    q_coef: FloatArray  # (n_mono,) X'QX = q_coef . monomials(X)

    @classmethod
    def build(cls, critic: PolynomialBasis, actor: PolynomialBasis, Q: FloatArray, m: int, with_u0: bool) -> MomentLayout:
        n = critic.n_vars
        pairs = (actor.exponents[:, None, :] + actor.exponents[None, :, :]).reshape(-1, n)
        eye = np.eye(n, dtype=np.int64)
        iq, jq = np.nonzero(np.triu(Q))
        distinct, look = _first_occurrence_unique(np.vstack([critic.exponents, pairs, eye[iq] + eye[jq]]))
        monomials = PolynomialBasis.from_exponents(distinct)
        l_phi, l = critic.n_features, actor.n_features
        q_coef = np.zeros(monomials.n_features)
        np.add.at(q_coef, look[l_phi + l * l :], np.where(iq == jq, 1.0, 2.0) * Q[iq, jq])
        return cls(l_phi, l, m, with_u0, monomials, look[:l_phi], look[l_phi : l_phi + l * l].reshape(l, l), q_coef)

    @cached_property
    def slices(self) -> dict[str, slice]:
        sizes = [("dphi", self.l_phi), ("mono", self.monomials.n_features), ("N", self.l_psi * self.m), ("dur", 1)]
        if self.with_u0:
            sizes += [("N0", self.l_psi * self.m), ("r0", 1)]
        out, start = {}, 0
        for name, size in sizes:
            out[name] = slice(start, start + size)
            start += size
        return out

    @property
    def n_moments(self) -> int:
        return list(self.slices.values())[-1].stop

    @property
    def n_unknowns(self) -> int:
        return self.l_phi + self.l_psi * self.m

    @cached_property
    def _pair_scatter(self) -> FloatArray:
        """(n_mono * l_psi, l_psi) 0/1 matrix: entry ``(r * l_psi + a, b)`` is 1 when ``psi_a psi_b`` is monomial r."""
        l = self.l_psi
        P = np.zeros((self.monomials.n_features, l, l))
        a, b = np.meshgrid(np.arange(l), np.arange(l), indexing="ij")
        P[self.pair_index, a, b] = 1.0
        return P.reshape(-1, l)

    def gram(self, total: FloatArray) -> FloatArray:
        """``int psi psi'`` over the data from the summed moment rows."""
        return total[self.slices["mono"]][self.pair_index]

    def design_map(self, W: FloatArray | None, R: FloatArray, discount: float, offset: bool = False) -> FloatArray:
        """Map ``T`` with ``[Lambda | Upsilon] = M @ T`` for the iteration with actor weights ``W``.

        ``W=None`` is the callable initial policy (its ``N0``/``r0`` moments). Unknowns are
        ``[w_V, W_u.ravel()]`` with ``W_u`` (l_psi, m) row-major; the equation of window k is
        ``(dphi - lambda int phi) w_V - 2 sum int psi' W_u R (u_i - u) = -int (X'QX + u_i'R u_i)``.
        ``offset`` adds one unknown ``c`` (column: the window duration), the constant rate at which
        noise of covariance ``Sigma`` biases every window (``E[phi(x + n)] = phi(x) + Sigma`` for
        quadratic terms); ``T`` then has ``p + 2`` columns.
        """
        sl, l_phi, l, m = self.slices, self.l_phi, self.l_psi, self.m
        p = self.n_unknowns
        mono = sl["mono"]
        T = np.zeros((self.n_moments, p + 1 + int(offset)))
        if offset:
            T[sl["dur"], p] = 1.0
            p += 1
        T[sl["dphi"], :l_phi] = np.eye(l_phi)
        T[mono.start + self.phi_index, np.arange(l_phi)] -= discount
        twoR = np.kron(np.eye(l), 2.0 * R)
        T[sl["N"], l_phi : l_phi + l * m] = twoR
        T[mono, p] = -self.q_coef
        if W is None:
            T[sl["N0"], l_phi : l_phi + l * m] = -twoR
            T[sl["r0"], p] = -1.0
            return T
        n_mono = self.monomials.n_features
        WR = W @ R
        T[mono, l_phi : l_phi + l * m] -= 2.0 * (self._pair_scatter @ WR).reshape(n_mono, l * m)
        T[mono, p] -= self._pair_scatter.reshape(n_mono, l * l) @ (WR @ W.T).reshape(-1)
        return T
