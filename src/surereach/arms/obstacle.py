"""Obstacles: axis-aligned rectangles for planar arms, boxes for arms in 3-D."""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np

from ..errors import SurereachError

__all__ = ["Obstacle", "obstacles_array"]


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, (bool, np.bool_))


class Obstacle:
    """An axis-aligned box in the workspace: ``Obstacle(x0, y0, x1, y1)``, the rectangle
    [x0, x1] x [y0, y1] of a planar arm's plane, or :meth:`box` (lo, hi) in 3-D."""

    __slots__ = ("lo", "hi")

    def __init__(self, *corners: float) -> None:
        if len(corners) not in (4, 6):
            raise SurereachError(f"an obstacle is X0 Y0 X1 Y1 (a rectangle) or X0 Y0 Z0 X1 Y1 Z1 (a box), got "
                                 f"{len(corners)} numbers {corners!r}")
        if not all(_is_number(v) for v in corners):
            raise SurereachError(f"obstacle corners must be numbers, got {corners!r}")
        if not all(math.isfinite(float(v)) for v in corners):
            raise SurereachError(f"obstacle corners must be finite, got {corners!r}")
        d = len(corners) // 2
        lo, hi = tuple(float(v) for v in corners[:d]), tuple(float(v) for v in corners[d:])
        if not all(a < b for a, b in zip(lo, hi)):
            names = "X0 Y0 X1 Y1 with X0 < X1 and Y0 < Y1" if d == 2 else "lo, hi with lo < hi on every axis"
            raise SurereachError(f"obstacle {corners!r} is degenerate: give it as {names}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    def __setattr__(self, name, value):
        raise AttributeError("an Obstacle is immutable")

    def __reduce__(self):           # copies and pickles rebuild it from its corners
        return Obstacle, self.lo + self.hi

    @staticmethod
    def square(cx: float, cy: float, size: float) -> "Obstacle":
        """A square of side `size` centred at (cx, cy)."""
        h = size / 2.0
        return Obstacle(cx - h, cy - h, cx + h, cy + h)

    @staticmethod
    def box(lo: Sequence[float], hi: Sequence[float]) -> "Obstacle":
        """The box between corners lo and hi (three coordinates each; two give a rectangle)."""
        lo, hi = tuple(lo), tuple(hi)
        if len(lo) != len(hi) or len(lo) not in (2, 3):
            raise SurereachError(f"a box's corners are two points of 3 (or 2) coordinates each, got {lo!r} and {hi!r}")
        return Obstacle(*lo, *hi)

    @property
    def dim(self) -> int:
        """2 for a rectangle, 3 for a box."""
        return len(self.lo)

    @property
    def x0(self) -> float:
        return self.lo[0]

    @property
    def y0(self) -> float:
        return self.lo[1]

    @property
    def x1(self) -> float:
        return self.hi[0]

    @property
    def y1(self) -> float:
        return self.hi[1]

    def as_array(self) -> np.ndarray:
        """(lo..., hi...) as kernels read it."""
        return np.array(self.lo + self.hi)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Obstacle) and (self.lo, self.hi) == (other.lo, other.hi)

    def __hash__(self) -> int:
        return hash((self.lo, self.hi))

    def __repr__(self) -> str:
        if self.dim == 2:
            return f"Obstacle(x0={self.x0}, y0={self.y0}, x1={self.x1}, y1={self.y1})"
        return f"Obstacle.box(lo={self.lo}, hi={self.hi})"


def obstacles_array(obstacles: Iterable[Obstacle | Sequence[float]], dim: int = 2) -> np.ndarray:
    """Obstacles as an (n, 2 dim) float array (lo..., hi... per row) for an arm of dimension
    `dim`; tuples of 2 dim numbers are accepted."""
    width = 2 * dim
    if isinstance(obstacles, Obstacle):
        obstacles = [obstacles]
    if isinstance(obstacles, np.ndarray) and obstacles.ndim == 2 and obstacles.shape[1] == width:
        obstacles = obstacles.tolist()
    corners = "(x0, y0, x1, y1)" if dim == 2 else "(x0, y0, z0, x1, y1, z1)"
    hint = f"give obstacles as a list of Obstacle or of {corners} tuples"
    try:
        items = list(obstacles)
    except TypeError:
        raise SurereachError(f"obstacles must be a list, got {obstacles!r}: {hint}") from None
    rows = []
    for o in items:
        if not isinstance(o, Obstacle):
            try:
                vals = tuple(o)
            except TypeError:
                raise SurereachError(f"obstacle {o!r} is not {'four' if dim == 2 else 'six'} numbers: {hint}") from None
            if len(vals) != width:
                raise SurereachError(f"obstacle {o!r} has {len(vals)} numbers, not {width} {corners}: {hint}")
            o = Obstacle(*vals)
        if o.dim != dim:
            kind = "a rectangle" if o.dim == 2 else "a box in 3-D"
            raise SurereachError(f"obstacle {o!r} is {kind}, but the arm moves in {dim}-D: "
                                 + ("give rectangles Obstacle(x0, y0, x1, y1)" if dim == 2
                                    else "give boxes Obstacle.box(lo, hi)"))
        rows.append(o.as_array())
    return np.array(rows, dtype=np.float64).reshape(-1, width)
