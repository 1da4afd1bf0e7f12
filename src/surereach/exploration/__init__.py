"""Exploration strategies: how the arm chooses its movements while it learns (Sec. 2.1, 3),
one module each, and the registry that makes them usable.

A strategy is a :class:`Strategy`: a name (the value of ``LearningParams.exploration``), its own
parameters (a frozen :class:`surereach.params.Params` dataclass, e.g. :class:`goal.GoalParams`)
and a maker ``make(arm, params, seed) -> Babbler``. The babbler (:class:`random.Babbler` or a
subclass) turns seeded random streams into the postures and commands the body model learns
from, chunk by chunk::

    run(n) -> (postures, commands)       # n steps, each (n, n_joints)
    refresh_every                        # steps between two refresh(model) calls (0: never)
    refresh(model)                       # at every multiple of refresh_every: read the model
    record(hand_winners)                 # after each chunk: its hand location winners
    change_arm(arm, bounds)              # the body changed
    state() / set_state(arrays)          # everything it holds, as arrays (saved with the model)

The learner (:meth:`surereach.BodyModel.learn_more`) cuts its chunks at the multiples of
refresh_every, so any chunking, checkpoint or save-and-load gives the same movements. A new
strategy is a module here plus one `register` line below (or a call to :func:`register` from
outside the package).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from .. import registry
from ..errors import SurereachError
from ..params import LearningParams, NoParams

__all__ = ["Strategy", "register", "get", "names", "REGISTRY", "babbler"]


@dataclass(frozen=True)
class Strategy:
    """An exploration strategy: see the module docstring for the babbler it makes."""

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
    if not callable(strategy.make):
        raise SurereachError(f"strategy {strategy.name!r}: make must be callable as make(arm, params, seed)")
    REGISTRY[strategy.name] = strategy
    return strategy


get = REGISTRY.lookup
"""The registered one of that name (a SurereachError naming the others if none)."""
names = REGISTRY.names
"""The names of the registered ones."""


def babbler(arm, params, seed: int):
    """The babbler of the strategy `params.exploration` names (LearningParams)."""
    return get(params.exploration).make(arm, params, seed)


from . import curiosity, goal, random  # noqa: E402

register(random.STRATEGY)
register(goal.STRATEGY)
register(curiosity.STRATEGY)
