"""The package's layout holds: kernels take few arguments (named tuples carry the rest), no
two modules import each other (directly or around a circle, lazy imports included), and
every choice the parameters offer is spelled once, in its registry."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import surereach as sr
from surereach import controllers, exploration, registry
from surereach.experiments import config

SRC = Path(sr.__file__).parent
MAX_KERNEL_ARGS = 16


def _modules() -> dict[str, ast.Module]:
    out = {}
    for f in SRC.rglob("*.py"):
        parts = f.relative_to(SRC).with_suffix("").parts
        name = ".".join(("surereach",) + parts).removesuffix(".__init__")
        out[name] = ast.parse(f.read_text())
    return out


def _is_kernel(fn: ast.FunctionDef) -> bool:
    return any("njit" in ast.unparse(d) for d in fn.decorator_list)


def test_no_kernel_takes_more_than_16_arguments():
    kernels = {(m, n.name): len(n.args.args) for m, tree in _modules().items() for n in ast.walk(tree)
               if isinstance(n, ast.FunctionDef) and _is_kernel(n)}
    assert len(kernels) > 40                     # the walk finds the kernels
    long = {k: v for k, v in kernels.items() if v > MAX_KERNEL_ARGS}
    assert not long, f"kernels taking more than {MAX_KERNEL_ARGS} arguments (pass a NamedTuple): {long}"


def _imports(name: str, tree: ast.Module, modules) -> set[str]:
    """The package modules `name` imports anywhere in its body (inside functions too)."""
    is_package = any(m.startswith(name + ".") for m in modules)
    here = name.split(".") if is_package else name.split(".")[:-1]
    out = set()
    for n in ast.walk(tree):
        if isinstance(n, ast.ImportFrom):
            base = here[:len(here) - (n.level - 1)] if n.level else []
            target = ".".join(base + ([n.module] if n.module else [])) if n.level else (n.module or "")
            for a in n.names:
                full = f"{target}.{a.name}"
                out.add(full if full in modules else target)
        elif isinstance(n, ast.Import):
            out |= {a.name for a in n.names}
    return {m for m in out if m in modules and m != name}


def test_no_module_imports_one_that_imports_it_back():
    modules = _modules()
    graph = {m: _imports(m, t, modules) for m, t in modules.items()}
    assert "surereach.params" in graph["surereach.controllers.graph"]       # the walk sees imports

    def reaches(start, goal, seen):
        for m in graph[start]:
            if m == goal:
                return [m]
            if m not in seen:
                seen.add(m)
                path = reaches(m, goal, seen)
                if path:
                    return [m] + path
        return None

    # a package's __init__ importing its own modules is how a registry fills: the modules must
    # then not import the package back, which is what the walk checks like any other circle
    for m in graph:
        path = reaches(m, m, set())
        assert path is None, "import circle: " + " -> ".join([m] + path)


def test_every_choice_is_spelled_once_in_its_registry():
    from surereach.cli import build_parser
    from surereach.params import LearningParams, ReachParams
    assert controllers.REGISTRY is registry.CONTROLLERS and exploration.REGISTRY is registry.STRATEGIES
    field = {f.name: f for f in dataclasses.fields(ReachParams)}["controller"]
    assert field.metadata["constraint"].values() == controllers.names()
    field = {f.name: f for f in dataclasses.fields(LearningParams)}["exploration"]
    assert field.metadata["constraint"].values() == exploration.names()
    assert config.Exploration().strategies == exploration.names()
    experiment = build_parser().commands["experiment"]
    choices = {a.dest: a.choices for a in experiment._actions if a.choices}
    assert tuple(choices["strategies"]) == exploration.names()
    assert tuple(choices["changes"]) == config.CHANGES
    assert tuple(choices["param"]) == tuple(config.SWEEP_FIELDS)
    assert tuple(choices["name"]) == config.NAMES
    js = (SRC / "explore_static" / "explore.js").read_text()
    for name in ("inhibition", "tolerance", "slopes", "step_cap"):     # the page asks the server
        assert f'"{name}"' not in js
