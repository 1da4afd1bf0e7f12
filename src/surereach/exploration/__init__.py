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

from . import curiosity, goal, random
from .base import REGISTRY, Strategy, babbler, get, names, register

__all__ = ["Strategy", "register", "get", "names", "REGISTRY", "babbler"]

register(random.STRATEGY)
register(goal.STRATEGY)
register(curiosity.STRATEGY)
