"""The registries of the components chosen by name: reaching controllers
(ReachParams.controller; filled by surereach.controllers), exploration strategies
(LearningParams.exploration; filled by surereach.exploration) and kinds of body (an arm's
``kind`` in model files, ``--arm``; filled by surereach.arms). Plain dicts here, so the
parameter classes read them without importing the components (which import the parameters'
base classes)."""

from __future__ import annotations

from typing import Any

from . import plugins
from .errors import SurereachError

__all__ = ["Registry", "CONTROLLERS", "STRATEGIES", "ARMS"]


class Registry(dict):
    """Registered components by name, in the order they were registered."""

    def __init__(self, what: str) -> None:
        super().__init__()
        self.what = what
        """The parameter that names them, for messages ("controller", "exploration")."""

    def lookup(self, name: str) -> Any:
        """The component of that name, or a SurereachError naming the registered ones."""
        if name not in self:
            plugins.load()
        try:
            return self[name]
        except KeyError:
            raise SurereachError(f"{self.what} must be one of {', '.join(map(repr, self))}, got {name!r}") from None

    def names(self) -> tuple[str, ...]:
        """The registered names (the plugins' included: surereach.plugins)."""
        plugins.load()
        return tuple(self)


CONTROLLERS = Registry("controller")
"""name -> surereach.controllers.Controller."""
STRATEGIES = Registry("exploration")
"""name -> surereach.exploration.Strategy."""
ARMS = Registry("kind of arm")
"""kind -> surereach.arms.kinds.ArmKind."""
