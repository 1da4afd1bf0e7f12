"""The Controller record, its registry and `register` (re-exported by surereach.controllers, whose
docstring says what a controller is)."""

from __future__ import annotations

import functools
import inspect
from dataclasses import dataclass
from typing import Any, Callable

from .. import registry, simulator
from .._cache import code_key
from ..errors import SurereachError
from ..params import SHARED, NoParams, ReachParams

__all__ = ["Controller", "NoParams", "register", "get", "names", "REGISTRY"]


@dataclass(frozen=True)
class Controller:
    """A reaching controller: see :mod:`surereach.controllers` for the kernels' signatures."""

    name: str
    config: type
    """The NamedTuple class of the config its builder makes (the kernels are chosen by it)."""
    build: Callable[[Any, Any, str, Any], tuple]
    """The builder, called as ``build(model, params, mode, rects)``; returns (config, state)."""
    start: Any
    """The kernel that begins a movement (``start(q, pts, task, body, cfg, state)``)."""
    command: Any
    """The kernel that decides each step's command (``command(q, pts, task, body, cfg, state, cmd)``)."""
    moved: Any
    """The kernel told that the arm moved (``moved(q, qp, pts, task, body, cfg, state)``)."""
    summary: str = ""
    """One line saying what it does."""
    reads_activity: bool = True
    """Whether its kernels read task.act and task.act_max, the activity propagated over the
    posture graph; if not, the loops skip the propagation (task.act is then all 0)."""
    params: type = NoParams
    """Its own parameters: a frozen dataclass of surereach.params.param fields (a Params
    subclass); ReachParams(controller=name, field=value) fills it in, and any other field is
    refused for this controller."""
    shared: tuple = SHARED
    """The shared ReachParams fields (params.SHARED) it reads; one of the others set is refused."""
    inhibit: Any = None
    """``inhibit(model, graph, rects, params) -> (n_nodes,) bool``: the posture nodes obstacles
    inhibit for it (task.inhibited; propagation skips them); None: none (a controller that
    keeps clear of obstacles its own way, or not at all)."""

    @property
    def loops(self) -> simulator.Loops:
        """The simulator's loops for this controller, kept in Numba's disk cache: the
        package's own loops for its own controllers, copies named by the sources of its
        kernels for one registered from outside (see surereach.simulator.loops)."""
        if self.start.py_func.__module__.startswith(_PACKAGE + "."):
            return simulator.loops()
        return simulator.loops(_code_key(self.start, self.command, self.moved, self.config))


_PACKAGE = __name__.rsplit(".", 1)[0]


@functools.lru_cache(maxsize=None)
def _code_key(start, command, moved, config) -> tuple[str, str]:
    return code_key((start, command, moved), config)


KERNEL_ARGS = {"start": ("q", "pts", "task", "body", "cfg", "state"),
               "command": ("q", "pts", "task", "body", "cfg", "state", "cmd"),
               "moved": ("q", "qp", "pts", "task", "body", "cfg", "state")}
"""The arguments the simulator's loops pass each kernel, in order (the names are free)."""


def _check_signature(name: str, which: str, fn, expected: tuple[str, ...]) -> None:
    """Refuse a function that cannot be called with the loops' positional arguments."""
    try:
        sig = inspect.signature(fn)
        sig.bind(*expected)
    except (TypeError, ValueError):
        got = "(" + ", ".join(inspect.signature(fn).parameters) + ")" if callable(fn) else repr(fn)
        raise SurereachError(f"controller {name!r}: {which} must take ({', '.join(expected)}), got {got}") from None


REGISTRY: dict[str, Controller] = registry.CONTROLLERS
"""The registered controllers by name (surereach.registry.CONTROLLERS)."""


def register(controller: Controller) -> Controller:
    """Make a controller usable as ``ReachParams(controller=name)``."""
    if not isinstance(controller, Controller):
        raise SurereachError(f"register takes a Controller, got {type(controller).__name__}")
    cfg = controller.config
    if not (isinstance(cfg, type) and issubclass(cfg, tuple) and hasattr(cfg, "_fields")):
        what = cfg.__name__ if isinstance(cfg, type) else type(cfg).__name__
        raise SurereachError(f"controller {controller.name!r}: its config must be a typing.NamedTuple class (the "
                             f"kernels take it, and Numba compiles for NamedTuples), got {what}")
    ReachParams.check_component(controller.name, controller.params)
    unknown = set(controller.shared) - set(SHARED)
    if unknown:
        raise SurereachError(f"controller {controller.name!r}: shared names unknown field(s) {', '.join(sorted(unknown))}"
                             f"; the shared ReachParams fields are {', '.join(SHARED)}")
    for which in ("start", "command", "moved"):
        kernel = getattr(controller, which)
        if not hasattr(kernel, "py_func"):
            raise SurereachError(f"controller {controller.name!r}: {which} must be a Numba kernel (@numba.njit)")
        _check_signature(controller.name, which, kernel.py_func, KERNEL_ARGS[which])
    if not callable(controller.build):
        raise SurereachError(f"controller {controller.name!r}: build must be callable as build(model, params, mode, "
                             "rects)")
    _check_signature(controller.name, "build", controller.build, ("model", "params", "mode", "rects"))
    known = simulator.KERNELS.get(controller.config)
    if known is not None and known != (controller.start, controller.command, controller.moved):
        raise SurereachError(f"config class {controller.config.__name__} already belongs to another controller")
    simulator.KERNELS[controller.config] = (controller.start, controller.command, controller.moved)
    REGISTRY[controller.name] = controller
    return controller


get = REGISTRY.lookup
"""The registered one of that name (a SurereachError naming the others if none)."""
names = REGISTRY.names
"""The names of the registered ones."""
