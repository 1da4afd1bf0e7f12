"""Damped least squares with a hand Jacobian J (m x n_joints, m the hand's dimension):
dq = J^T (J J^T + mu^2 I)^-1 e.

The controllers that move the hand along a learned Jacobian (controllers/approach.py,
controllers/straight.py) solve through the m x m Gram matrix: `gram2` forms it for the
plane, `damped_solve` solves it for any m (in the plane by the same closed form).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["gram2", "damped_solve"]


@nb.njit(cache=True, inline="always")
def gram2(J, mu2):
    """The damped Gram matrix J J^T + mu2 I of a 2 x n Jacobian, as (a00, a01, a11)."""
    a00 = mu2
    a01 = 0.0
    a11 = mu2
    for j in range(J.shape[1]):
        a00 += J[0, j] * J[0, j]
        a01 += J[0, j] * J[1, j]
        a11 += J[1, j] * J[1, j]
    return a00, a01, a11


@nb.njit(cache=True)
def damped_solve(J, e, mu2, y):
    """y <- (J J^T + mu2 I)^-1 e for an m x n Jacobian J and error e (m,): in the plane by
    the 2 x 2 closed form (gram2), else by Cholesky factorisation (in a fixed order of
    operations, so no BLAS kernel chosen by CPU changes a bit)."""
    m = J.shape[0]
    if m == 2:
        a00, a01, a11 = gram2(J, mu2)
        det = a00 * a11 - a01 * a01
        y[0] = (a11 * e[0] - a01 * e[1]) / det
        y[1] = (a00 * e[1] - a01 * e[0]) / det
        return
    L = np.zeros((m, m))
    for i in range(m):
        for k in range(i + 1):
            v = mu2 if i == k else 0.0
            for j in range(J.shape[1]):
                v += J[i, j] * J[k, j]
            for r in range(k):
                v -= L[i, r] * L[k, r]
            L[i, k] = math.sqrt(v) if i == k else v / L[k, k]
    for i in range(m):
        v = e[i]
        for r in range(i):
            v -= L[i, r] * y[r]
        y[i] = v / L[i, i]
    for i in range(m - 1, -1, -1):
        v = y[i]
        for r in range(i + 1, m):
            v -= L[r, i] * y[r]
        y[i] = v / L[i, i]
