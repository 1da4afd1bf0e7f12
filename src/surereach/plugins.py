"""Controllers, exploration strategies and kinds of body from outside the package: plugins.

A plugin is a Python module that registers its components when imported
(``surereach.controllers.register(Controller(...))``, ``surereach.exploration.register(
Strategy(...))``, ``surereach.arms.register(MyArm, named={"mine": MyArm})``). Two ways make
one known everywhere (the CLI, model files, the experiments' workers, the explorer):

- an installed package declares it in an entry point group, ``surereach.controllers``,
  ``surereach.strategies`` or ``surereach.arms`` (``[project.entry-points."surereach.controllers"] mine =
  "my_package.my_controller"``): :func:`load` imports every such module;
- ``surereach --plugin MODULE ...`` (repeatable) or the environment variable
  ``SUREREACH_PLUGINS`` (module names separated by commas), which the CLI sets for the worker
  processes it starts, so they import the same modules.
"""

from __future__ import annotations

import functools
import importlib
import os
from importlib import metadata

from .errors import SurereachError

__all__ = ["GROUPS", "ENV", "load", "announce"]

GROUPS = ("surereach.controllers", "surereach.strategies", "surereach.arms")
"""The entry point groups whose modules :func:`load` imports."""
ENV = "SUREREACH_PLUGINS"
"""The environment variable naming plugin modules, separated by commas."""

_LOADED: set[str] = set()


@functools.cache
def _entry_points() -> tuple[str, ...]:
    """The modules of GROUPS' entry points (read once per process)."""
    return tuple(ep.value.split(":")[0].strip() for g in GROUPS for ep in metadata.entry_points(group=g))


def load(modules=()) -> list[str]:
    """Import the plugin modules: `modules`, those named in SUREREACH_PLUGINS, and every entry
    point of GROUPS, each once per process. Returns the names imported by this call; a module
    that cannot be imported is a SurereachError naming it. The registries call it before they
    answer (surereach.registry), so a plugin is known wherever its name is used."""
    names = [m for m in modules] + [m.strip() for m in os.environ.get(ENV, "").split(",") if m.strip()]
    names += list(_entry_points())
    done = []
    for name in names:
        if name in _LOADED:
            continue
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise SurereachError(f"plugin {name!r} cannot be imported: {exc}") from exc
        _LOADED.add(name)
        done.append(name)
    return done


def announce(modules) -> None:
    """Name `modules` in SUREREACH_PLUGINS for the processes started from this one (workers)."""
    given = [m.strip() for m in os.environ.get(ENV, "").split(",") if m.strip()]
    os.environ[ENV] = ",".join(dict.fromkeys(given + list(modules)))
