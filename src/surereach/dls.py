"""Damped least squares with a hand Jacobian J (m x n_joints, m the hand's dimension):
dq = W J^T (J W J^T + mu^2 I)^-1 e, W a diagonal of joint weights.

One kernel, `damped_solve`, for every place that moves the hand along a learned Jacobian:
the approach and straight controllers (W = I) and goal babbling (joints pressing into a
limit weighted down). Each keeps its own damping mu^2 (the controllers 0.01, goal babbling
0.1^2), chosen with it; the planar results were measured with them.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["damped_solve", "cholesky_solve", "cholesky_factor", "solve_rows"]


@nb.njit(cache=True, inline="always")
def cholesky_solve(L, b, y, x):
    """x <- A^-1 b for A = L L^T, L (n, n) lower triangular: L y = b forward, then L^T x = y
    backward (x may be y itself), in a fixed order of operations."""
    n = L.shape[0]
    for i in range(n):
        v = b[i]
        for r in range(i):
            v -= L[i, r] * y[r]
        y[i] = v / L[i, i]
    for i in range(n - 1, -1, -1):
        v = y[i]
        for r in range(i + 1, n):
            v -= L[r, i] * x[r]
        x[i] = v / L[i, i]


@nb.njit(cache=True)
def cholesky_factor(A, L):
    """L <- the lower triangular Cholesky factor of the symmetric positive definite A (n, n),
    in a fixed order of operations; returns L."""
    n = A.shape[0]
    for i in range(n):
        for k in range(i + 1):
            v = A[i, k]
            for r in range(k):
                v -= L[i, r] * L[k, r]
            L[i, k] = math.sqrt(v) if i == k else v / L[k, k]
        for k in range(i + 1, n):
            L[i, k] = 0.0
    return L


@nb.njit(cache=True)
def solve_rows(A, R, L):
    """R <- R A^-1 for a small symmetric positive definite A (n, n), each row of R solved
    by Cholesky (no LAPACK, so no SciPy needed by Numba), L (n, n) the factor's room (A
    itself may serve: it is factored in place)."""
    cholesky_factor(A, L)
    for r in range(R.shape[0]):
        # A symmetric: row r of R A^-1 solves A x = R[r]
        cholesky_solve(L, R[r], R[r], R[r])


@nb.njit(cache=True)
def damped_solve(J, e, mu2, y, w):
    """y <- (J W J^T + mu2 I)^-1 e for an m x n Jacobian J, joint weights w (n,) (W = diag(w);
    ones for plain damped least squares, so dq = W J^T y) and error e (m,): in the plane by
    the 2 x 2 closed form, else by Cholesky factorisation (in a fixed order of operations, so
    no BLAS kernel chosen by CPU changes a bit). With w = 1 the plane's products are gram2's."""
    m = J.shape[0]
    if m == 2:
        a00 = mu2
        a01 = 0.0
        a11 = mu2
        for j in range(J.shape[1]):
            a00 += w[j] * J[0, j] * J[0, j]
            a01 += w[j] * J[0, j] * J[1, j]
            a11 += w[j] * J[1, j] * J[1, j]
        det = a00 * a11 - a01 * a01
        y[0] = (a11 * e[0] - a01 * e[1]) / det
        y[1] = (a00 * e[1] - a01 * e[0]) / det
        return
    L = np.zeros((m, m))
    for i in range(m):
        for k in range(i + 1):
            v = mu2 if i == k else 0.0
            for j in range(J.shape[1]):
                v += w[j] * J[i, j] * J[k, j]
            for r in range(k):
                v -= L[i, r] * L[k, r]
            L[i, k] = math.sqrt(v) if i == k else v / L[k, k]
    cholesky_solve(L, e, y, y)
