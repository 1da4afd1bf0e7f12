"""The registry of kinds of body: :func:`register` makes a subclass of
:class:`~surereach.arms.base.Arm` known to model files (its ``kind``), to the command line
(``--arm NAME``, ``--arm FILE``) and to the experiments' workers, as
:func:`surereach.controllers.register` does for controllers.

A kind registered from outside the package (a plugin module, ``surereach --plugin``, or an
installed package's entry point in the group ``surereach.arms``) is found wherever a file or
a command names it (surereach.plugins).
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

from .. import plugins, registry
from ..errors import SurereachError
from .base import Arm

__all__ = ["ArmKind", "register", "get", "names", "arm_from_dict", "named_arm", "body_names", "file_suffixes", "REGISTRY"]


@dataclass(frozen=True)
class ArmKind:
    """A registered kind of body."""

    cls: type
    """The Arm subclass; its ``kind`` names it in model files."""
    named: Mapping[str, Callable[..., Arm]] = field(default_factory=dict)
    """The bodies a command line names (``--arm NAME``): name -> a factory called with the
    overrides given (``max_step=``, ``noise=``)."""
    files: Mapping[str, Callable[..., Arm]] = field(default_factory=dict)
    """File suffixes (lower case, with the dot) -> the reader of such a file, called as
    ``reader(path, max_step=..., noise=...)`` with the overrides given."""

    @property
    def name(self) -> str:
        return self.cls.kind


REGISTRY: dict[str, ArmKind] = registry.ARMS
"""The registered kinds of body by their ``kind`` (surereach.registry.ARMS)."""

_OWN = ("kind", "to_dict", "from_dict", "point_names", "reach", "_build_spec")
"""What a kind must define itself (the base class only declares them)."""


def register(cls: type, named: Mapping[str, Callable[..., Arm]] | None = None,
             files: Mapping[str, Callable[..., Arm]] | None = None) -> ArmKind:
    """Make a kind of body known by its ``cls.kind``: model files that record it load, and
    ``--arm NAME`` builds ``named[NAME]`` (``--arm FILE`` with a suffix of `files` reads it).
    Refused in one line: a class that is not an Arm, or leaves one of kind, to_dict,
    from_dict, point_names, reach, _build_spec to the base class; a kind, name or suffix
    another kind has."""
    if not (isinstance(cls, type) and issubclass(cls, Arm)):
        what = cls.__name__ if isinstance(cls, type) else type(cls).__name__
        raise SurereachError(f"register takes a subclass of surereach.arms.Arm, got {what}")
    kind = cls.__dict__.get("kind", getattr(cls, "kind", ""))
    if not isinstance(kind, str) or not kind or kind == Arm.kind:
        raise SurereachError(f"{cls.__name__} must name its kind (a class attribute kind = 'name'), got {kind!r}")
    missing = [m for m in _OWN[1:] if getattr(cls, m, None) is getattr(Arm, m, None)]
    if missing:
        raise SurereachError(f"arm kind {kind!r}: {cls.__name__} must define {', '.join(missing)} (the base class "
                             "only declares them)")
    if not isinstance(inspect.getattr_static(cls, "from_dict"), classmethod):
        raise SurereachError(f"arm kind {kind!r}: {cls.__name__}.from_dict must be a classmethod")
    named, files = dict(named or {}), {str(s).lower(): r for s, r in (files or {}).items()}
    for what, table in (("name", named), ("file suffix", files)):
        for key, factory in table.items():
            if not isinstance(key, str) or not key or not callable(factory):
                raise SurereachError(f"arm kind {kind!r}: each {what} must be a string with a callable, got "
                                     f"{key!r}: {factory!r}")
    bad = [s for s in files if not s.startswith(".")]
    if bad:
        raise SurereachError(f"arm kind {kind!r}: file suffixes start with a dot, got {bad[0]!r}")
    old = REGISTRY.get(kind)
    if old is not None and old.cls is not cls:
        raise SurereachError(f"arm kind {kind!r} is registered already, by {old.cls.__module__}.{old.cls.__name__}")
    for other in REGISTRY.values():
        if other.cls is cls:
            continue
        taken = sorted(set(named) & set(other.named)) + sorted(set(files) & set(other.files))
        if taken:
            raise SurereachError(f"arm kind {kind!r}: {taken[0]!r} names a body of kind {other.name!r} already")
    entry = ArmKind(cls, named, files)
    REGISTRY[kind] = entry
    return entry


get = REGISTRY.lookup
"""The registered kind of that name (a SurereachError naming the others if none)."""
names = REGISTRY.names
"""The registered kinds."""


def arm_from_dict(d: dict) -> Arm:
    """The arm a ``to_dict`` described (a planar arm's dict names no kind: files of 0.1 and 0.2)."""
    if not isinstance(d, dict):
        raise SurereachError(f"an arm is described by a dict, got {type(d).__name__}")
    kind = d.get("kind", "planar")
    if not isinstance(kind, str) or kind not in REGISTRY:
        plugins.load()
    if kind not in REGISTRY:
        raise SurereachError(f"unknown kind of arm {kind!r}: one of {', '.join(map(repr, REGISTRY))} (a kind from "
                             "a plugin loads with --plugin MODULE or its entry point)")
    return REGISTRY[kind].cls.from_dict(d)


def _named() -> dict[str, Callable[..., Arm]]:
    return {k: f for entry in REGISTRY.values() for k, f in entry.named.items()}


def _readers() -> dict[str, Callable[..., Arm]]:
    return {k: f for entry in REGISTRY.values() for k, f in entry.files.items()}


def body_names() -> tuple[str, ...]:
    """The names ``--arm NAME`` takes (every registered kind's, the plugins' included)."""
    plugins.load()
    return tuple(_named())


def file_suffixes() -> tuple[str, ...]:
    """The file suffixes ``--arm FILE`` reads."""
    plugins.load()
    return tuple(_readers())


def named_arm(name: str, max_step: float | None = None, noise: float | None = None, **options) -> Arm:
    """The body a command line names: a registered name ("planar", the default planar arm;
    "pusher", Gymnasium's Pusher arm; a plugin's) or the path of a file a registered kind
    reads by its suffix (MJCF or URDF: surereach.arms.from_mujoco, the file's whole chain of
    hinge joints); max_step and noise override the body's own; `options` (those not None)
    go to a file's reader (from_mujoco's joints, points, locked, tool, package_dirs)."""
    kw = {k: v for k, v in (("max_step", max_step), ("noise", noise)) if v is not None}
    options = {k: v for k, v in options.items() if v is not None}
    if name not in _named():
        plugins.load()
    named, readers = _named(), _readers()
    if name in named:
        if options:
            raise SurereachError(f"{', '.join(options)} apply to an arm read from a file, not to {name!r}")
        return named[name](**kw)
    suffix = Path(name).suffix.lower()
    if suffix in readers:
        return readers[suffix](name, **kw, **options)
    if Path(name).exists():
        raise SurereachError(f"no kind of arm reads {name!r}: its suffix {suffix or '(none)'!r} is none of "
                             f"{', '.join(readers)}")
    raise SurereachError(f"unknown arm {name!r}: give one of {', '.join(map(repr, named))} or a file "
                         f"({', '.join(readers)})")
