import numpy as np
import pytest
from scipy.linalg import expm


def _zoh(A, B, policy, x0, t):
    """Sampled-data simulation of xdot = A x + B u with u_k = policy(k, x_k) held on each (uniform) interval.

    Written here with scipy's expm so the trainer's tests do not depend on the examples' simulator.
    """
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * (t[1] - t[0]))
    x, u = np.empty((len(t), n)), np.empty((len(t) - 1, m))
    x[0] = x0
    for k in range(len(t) - 1):
        u[k] = policy(k, x[k])
        x[k + 1] = E[:n, :n] @ x[k] + E[:n, n:] @ u[k]
    return x, u


@pytest.fixture(scope="session")
def zoh():
    return _zoh
