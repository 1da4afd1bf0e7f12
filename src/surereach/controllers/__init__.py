"""Reaching controllers, one module each, and the registry that makes them usable.

A controller is a :class:`Controller`: a name (the value of ``ReachParams.controller``),
its own parameters (a frozen :class:`surereach.params.Params` dataclass, e.g.
:class:`graph.GraphParams`), the NamedTuple class of its config, a builder that turns
(model, params, mode, obstacles as an (n, 4) array of rectangles) into that config and the
controller's initial state, and three Numba kernels with fixed signatures, run by the loops of :mod:`surereach.simulator` (the simulator, the batch
evaluation and the Gymnasium policy alike)::

    start(q, pts, task, body, cfg, state)             # a movement begins at posture q
    command(q, pts, task, body, cfg, state, cmd) -> int  # cmd <- next command; CONTINUE
                                                      # or the Reason the movement ends
    moved(q, qp, pts, task, body, cfg, state)         # the arm moved from qp to q

q is the sensed posture, pts the sensed arm points (hand last), task a simulator.Task
(goal, plan), body a simulator.Body (posture graph, nearest-node index, arm). The
state is whatever the builder made (a NamedTuple of arrays, or of NamedTuples of them);
kernels change it in place, and a batch run in threads gives each thread a copy of it, so
what an earlier trial left there may save work but must not change a trial (the config is shared and
read only). A new controller is a module here plus one `register` line at the end (or a call to
:func:`register` from outside the package).
"""

from __future__ import annotations

from . import approach, graph, straight
from .base import REGISTRY, Controller, NoParams, get, names, register

__all__ = ["Controller", "NoParams", "register", "get", "names", "REGISTRY"]

register(graph.CONTROLLER)
register(approach.CONTROLLER)
register(straight.CONTROLLER)
