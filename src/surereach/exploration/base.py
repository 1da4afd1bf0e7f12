"""The Strategy record, its registry and `register` (re-exported by surereach.exploration, whose
docstring says what a strategy is)."""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Any, Callable

from .. import registry
from ..errors import SurereachError
from ..params import LearningParams, NoParams

__all__ = ["Strategy", "register", "get", "names", "REGISTRY", "babbler"]


@dataclass(frozen=True)
class Strategy:
    """An exploration strategy: see :mod:`surereach.exploration` for the babbler it makes."""

    name: str
    make: Callable[[Any, Any, int], Any]
    """``make(arm, params, seed)``: its babbler for an arm, the LearningParams and the seed."""
    params: type = NoParams
    """Its own parameters: a frozen dataclass of surereach.params.param fields (a Params
    subclass); LearningParams(exploration=name, field=value) fills it in, and any other
    strategy's field is refused."""
    summary: str = ""
    """One line saying what it does."""


REGISTRY: dict[str, Strategy] = registry.STRATEGIES
"""The registered strategies by name (surereach.registry.STRATEGIES)."""


def register(strategy: Strategy) -> Strategy:
    """Make a strategy usable as ``LearningParams(exploration=name)``."""
    if not isinstance(strategy, Strategy):
        raise SurereachError(f"register takes a Strategy, got {type(strategy).__name__}")
    LearningParams.check_component(strategy.name, strategy.params)
    try:
        inspect.signature(strategy.make).bind("arm", "params", "seed")
    except (TypeError, ValueError):
        raise SurereachError(f"strategy {strategy.name!r}: make must be callable as make(arm, params, seed) and "
                             f"return its babbler, got {strategy.make!r}") from None
    REGISTRY[strategy.name] = strategy
    return strategy


get = REGISTRY.lookup
"""The registered one of that name (a SurereachError naming the others if none)."""
names = REGISTRY.names
"""The names of the registered ones."""


def babbler(arm, params, seed: int):
    """The babbler of the strategy `params.exploration` names (LearningParams)."""
    return get(params.exploration).make(arm, params, seed)
