"""Checks of plain user input that every module shares, in one wording: counts and seeds,
location targets, and the constraints parameter fields declare (Interval, Options).

Parameter dataclasses declare a constraint beside each field (params.py) and the
shared base class checks them; the CLI reads the same constraints for its option types
and choices. Postures are checked against the arm they belong to (Arm.check_postures).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .errors import SurereachError
from .geometry import coordinates, distances

__all__ = ["check_int", "check_target", "check_targets", "Interval", "Options", "JointGroups", "starts_mask"]


def check_int(name: str, value, minimum: int = 0, kind: str | None = None) -> int:
    """`value` as an int, refused (SurereachError naming `name`) unless it is an integer
    (a bool is not) of at least `minimum`; `kind` overrides the wording of what it must be."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        if kind is None:
            kind = {0: "a non-negative integer", 1: "a positive integer"}.get(minimum, f"an integer >= {minimum}")
        raise SurereachError(f"{name} must be {kind}, got {value!r}")
    return int(value)


def _coords(dim: int) -> str:
    names = coordinates(dim)
    return f"{('two', 'three')[len(names) - 2]} numbers ({', '.join(names)})"


def check_targets(reach: float, targets, name: str = "target", inner: float = 0.0, base=None) -> np.ndarray:
    """Location targets as a finite float array (..., dim), each within `reach` of the arm's
    base (default the origin of the plane, (0, 0); its length gives dim) and no nearer to it
    than `inner` (the arm's inner_reach)."""
    base = np.zeros(2) if base is None else np.asarray(base, dtype=np.float64)
    dim = base.shape[0]
    try:
        x = np.array(targets, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise SurereachError(f"{name} must be {_coords(dim)}, got {targets!r}") from exc
    if x.ndim == 0 or x.shape[-1] != dim:
        other = {2: ": a target in the plane, for an arm in 3-D?",
                 3: ": a target in 3-D, for a planar arm?"}.get(x.shape[-1] if x.ndim else 0, "") \
            if x.ndim and x.shape[-1] in (2, 3) else ""
        raise SurereachError(f"{name} must be {_coords(dim)}, got shape {x.shape}{other}")
    if not np.all(np.isfinite(x)):
        raise SurereachError(f"{name} must be finite, got {targets!r}")
    at = "(" + ", ".join(f"{v:g}" for v in base.tolist()) + ")"
    dist = distances(x, base)
    far = dist > reach + 1e-9
    if far.any():
        first = x[far][0].tolist()
        where = f"the arm reaches at most {reach:g} from its base at {at}"
        if x.ndim == 1:
            raise SurereachError(f"{name} {first} is outside the workspace: {where}")
        raise SurereachError(f"{int(far.sum())} {name}(s) lie outside the workspace ({where}), the first {first}")
    near = dist < inner - 1e-9
    if near.any():
        first = x[near][0].tolist()
        where = f"the hand cannot come nearer than {inner:.3g} to the base at {at} within the joint limits"
        if x.ndim == 1:
            raise SurereachError(f"{name} {first} is inside the ring around the base the arm cannot reach: {where}")
        raise SurereachError(f"{int(near.sum())} {name}(s) lie inside the ring around the base the arm cannot reach "
                             f"({where}), the first {first}")
    return x


def check_target(reach: float, target, name: str = "target", inner: float = 0.0, base=None) -> np.ndarray:
    """One location target as a finite (dim,) array within `reach` of the base and no nearer than `inner`."""
    x = check_targets(reach, target, name, inner, base)
    if x.ndim != 1:
        raise SurereachError(f"{name} must be {_coords(x.shape[-1])}, got shape {x.shape}")
    return x


@dataclass(frozen=True)
class Interval:
    """A number in [lo, hi] (`closed` says which ends belong to it), optionally an integer."""

    lo: float
    hi: float
    closed: str = "both"
    """"both", "left", "right" or "neither"."""
    integer: bool = False
    hint: str = ""
    """Appended to the error message (why the bound is what it is)."""

    @property
    def type(self) -> type:
        return int if self.integer else float

    def describe(self) -> str:
        left = "[" if self.closed in ("both", "left") else "("
        right = "]" if self.closed in ("both", "right") else ")"
        show = (lambda v: f"{int(v):,}") if self.integer else (lambda v: f"{v:g}")
        return f"{left}{show(self.lo)}, {show(self.hi)}{right}"

    def check(self, name: str, value: Any):
        """`value` (an int for an integer interval), or SurereachError."""
        kind = "an integer" if self.integer else "a number"
        if isinstance(value, (np.integer, np.floating)):
            value = value.item()  # plain Python numbers, so parameters stay JSON data
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                self.integer and not float(value).is_integer()):
            raise SurereachError(f"{name} must be {kind}, got {value!r} ({type(value).__name__}){self.hint}")
        v = float(value)
        if not math.isfinite(v):
            raise SurereachError(f"{name} must be finite, got {value!r}{self.hint}")
        bad_lo = v < self.lo if self.closed in ("both", "left") else v <= self.lo
        bad_hi = v > self.hi if self.closed in ("both", "right") else v >= self.hi
        if bad_lo or bad_hi:
            raise SurereachError(f"{name} must be in {self.describe()}, got {value!r}{self.hint}")
        return int(value) if self.integer else value


@dataclass(frozen=True)
class Options:
    """One of a set of strings; `choices` may be a function, for sets that grow at run
    time (the registered controllers)."""

    choices: tuple[str, ...] | Callable[[], tuple[str, ...]]

    @property
    def type(self) -> type:
        return str

    def values(self) -> tuple[str, ...]:
        return tuple(self.choices() if callable(self.choices) else self.choices)

    def describe(self) -> str:
        return ", ".join(map(repr, self.values()))

    def check(self, name: str, value: Any):
        if not isinstance(value, str) or value not in self.values():
            raise SurereachError(f"{name} must be one of {self.describe()}, got {value!r}")
        return value


def _parse_groups(text: str):
    """A grouping as the command line spells it: "auto", "none", or joint indices with commas
    inside a group and semicolons or slashes between groups ("0,1,2;3,4;5,6")."""
    t = text.strip().lower()
    if t in ("auto", "none"):
        return None if t == "none" else "auto"
    try:
        return tuple(tuple(int(v) for v in g.split(",")) for g in t.replace("/", ";").split(";"))
    except ValueError:
        raise SurereachError(f"posture modules must be auto, none or joint groups such as 0,1,2;3,4;5,6, "
                             f"got {text!r}") from None


@dataclass(frozen=True)
class JointGroups:
    """None, "auto", or a partition of the joints into groups (lists of joint indices).
    How many joints there are is not known here: the model checks the partition against
    its arm (surereach.modular.resolve_groups)."""

    type = staticmethod(_parse_groups)
    integer = False

    def describe(self) -> str:
        return "None, 'auto' or joint groups such as ((0, 1, 2), (3, 4), (5, 6))"

    def check(self, name: str, value: Any):
        if value is None or value == "auto":
            return value
        if isinstance(value, str) or not hasattr(value, "__iter__"):
            raise SurereachError(f"{name} must be {self.describe()}, got {value!r}")
        groups = []
        for g in value:
            if isinstance(g, (str, bytes)) or not hasattr(g, "__iter__"):
                raise SurereachError(f"{name} must be {self.describe()}: each group a list of joint indices, "
                                     f"got {g!r}")
            groups.append(tuple(check_int(f"a joint index of {name}", j) for j in g))
        if not groups or any(not g for g in groups):
            raise SurereachError(f"{name} must hold at least one group and no empty group, got {value!r}")
        return tuple(groups)


def starts_mask(starts, T: int) -> np.ndarray:
    """learn_from's `starts` (step indices or a bool mask) as a (T,) bool mask."""
    if starts is None:
        return np.zeros(T, bool)
    a = np.asarray(starts)
    if a.dtype == bool:
        if a.shape != (T,):
            raise SurereachError(f"starts as a mask must have shape ({T},), got {a.shape}")
        return a.copy()
    if a.ndim != 1 or (a.size and not np.issubdtype(a.dtype, np.integer)):
        raise SurereachError(f"starts must be step indices or a ({T},) bool mask, got {starts!r}")
    if a.size and (a.min() < 0 or a.max() >= T):
        raise SurereachError(f"starts must be step indices 0 to {T - 1}, got {a.min()} to {a.max()}")
    m = np.zeros(T, bool)
    m[a.astype(np.int64)] = True
    return m
