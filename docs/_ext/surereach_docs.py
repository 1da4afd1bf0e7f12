"""The documentation's own Sphinx extension.

- ``.. surereach-cli::`` writes the help of every `surereach` command from its parser, so
  the CLI page cannot drift from the code;
- a constant of ``surereach.__all__`` (MODES, REASONS, ...) is documented by the docstring
  that follows its assignment in the module defining it (autodoc would show its type's).
"""

from __future__ import annotations

from docutils import nodes
from docutils.parsers.rst import Directive


def _commands(parser):
    import argparse
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield name, sub
                for deeper, subsub in _commands(sub):
                    yield f"{name} {deeper}", subsub


class SurereachCli(Directive):
    has_content = False

    def run(self):
        from surereach.cli import build_parser
        parser = build_parser()
        out = [_help(parser)]
        for name, sub in _commands(parser):
            sec = nodes.section(ids=[nodes.make_id(f"surereach {name}")])
            sec += nodes.title(text=f"surereach {name}")
            sec += _help(sub)
            out.append(sec)
        return out


def _help(parser):
    block = nodes.literal_block(text=parser.format_help())
    block["language"] = "text"
    return block


def _constant_docstring(app, what, name, obj, options, lines):
    if what != "data" or not name.startswith("surereach."):
        return
    import importlib
    import pkgutil

    from sphinx.pycode import ModuleAnalyzer
    import surereach
    attr = name.rsplit(".", 1)[1]
    modules = ["surereach"] + [f"surereach.{m.name}" for m in pkgutil.iter_modules(surereach.__path__)
                               if m.name != "__main__"]
    for modname in modules:
        mod = importlib.import_module(modname)
        if getattr(mod, attr, None) is obj:
            doc = ModuleAnalyzer.for_module(modname).find_attr_docs().get(("", attr))
            if doc:
                lines[:] = list(doc)
                return


def setup(app):
    app.add_directive("surereach-cli", SurereachCli)
    app.connect("autodoc-process-docstring", _constant_docstring)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
