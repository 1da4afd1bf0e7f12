"""Damped least squares with a hand Jacobian J (2 x n_joints): dq = J^T (J J^T + mu^2 I)^-1 e.

The controllers that move the hand along a learned Jacobian (controllers/approach.py,
controllers/straight.py) solve through the same 2 x 2 matrix; `gram2` forms it.
"""

from __future__ import annotations

import numba as nb

__all__ = ["gram2"]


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
