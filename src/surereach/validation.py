"""Checks of plain user input that every module shares: counts and seeds, in one wording.

Parameter dataclasses validate their own fields (params.py); postures and targets are
checked against the arm they belong to (arm.py, planning.py).
"""

from __future__ import annotations

import numpy as np

from .errors import SurereachError

__all__ = ["check_int"]


def check_int(name: str, value, minimum: int = 0, kind: str | None = None) -> int:
    """`value` as an int, refused (SurereachError naming `name`) unless it is an integer
    (a bool is not) of at least `minimum`; `kind` overrides the wording of what it must be."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        if kind is None:
            kind = {0: "a non-negative integer", 1: "a positive integer"}.get(minimum, f"an integer >= {minimum}")
        raise SurereachError(f"{name} must be {kind}, got {value!r}")
    return int(value)
