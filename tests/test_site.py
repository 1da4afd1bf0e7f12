"""The documentation site (docs/): it builds with warnings as errors, its reference has every
public name with its docstring, and no internal link or anchor is broken."""

from __future__ import annotations

import html
import inspect
import re
import subprocess
import sys
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

import surereach as sr

pytest.importorskip("sphinx", reason="the site needs the test extras (pip install -e '.[test]')")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    p = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                        str(ROOT / "docs"), str(out), "-d", str(out / ".doctrees")],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    return out


def text_of(page: Path) -> str:
    t = re.sub(r"<(script|style)\b.*?</\1>", " ", page.read_text(), flags=re.S)
    return html.unescape(re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", t)))


def test_every_public_name_is_in_the_reference_with_its_docstring(site):
    api = text_of(site / "api.html")
    for name in sr.__all__:
        obj = getattr(sr, name)
        assert f"surereach. {name}" in api, name
        if inspect.isclass(obj) or inspect.isfunction(obj):
            doc = inspect.getdoc(obj)
        else:                       # a constant: the docstring after its assignment
            doc = {"MODES": "The goal-activation configurations", "REASONS": "The names of the reasons",
                   "PAPER_TABLE1": "Table 1 of the paper", "__version__": "The package version"}[name]
        first = re.sub(r"[`*]", "", doc.strip().splitlines()[0])
        words = " ".join(first.split()[:5])
        assert words in api.replace("“", '"').replace("”", '"'), (name, words)


def test_every_tutorial_ran_top_to_bottom_with_its_outputs(site):
    """The build executes each notebook (an error fails it); the execution table says each
    ran, and the rendered pages carry their outputs (figures, values)."""
    table = text_of(site / "tutorials" / "index.html")
    notebooks = sorted(p.stem for p in (ROOT / "docs" / "tutorials").glob("*.ipynb"))
    assert len(notebooks) == 4
    times = {}
    for name in notebooks:
        m = re.search(rf"tutorials/{re.escape(name)} .*? force (\d+\.\d+) ✅", table)
        assert m, f"{name} not executed: {table}"
        times[name] = float(m.group(1))
        page = (site / "tutorials" / f"{name}.html").read_text()
        assert "cell_output" in page, name
    for name in ("learn-and-inspect", "reaching"):
        assert "<img" in (site / "tutorials" / f"{name}.html").read_text(), name
    print("tutorial run times, s:", times)        # reported (pytest -s), not asserted: timing is a benchmark's


def test_the_cli_page_is_every_command_s_help(site):
    cli = text_of(site / "cli.html")
    for command in ("learn", "reach", "evaluate", "demo", "experiment", "figure", "report"):
        assert f"surereach {command}" in cli
    assert "--checkpoint-every" in cli and "--threads" in cli


def test_no_internal_link_or_anchor_is_broken(site):
    ids = {}
    pages = sorted(p for p in site.rglob("*.html") if "_static" not in p.parts)
    for p in pages:
        ids[p.resolve()] = set(re.findall(r'\bid="([^"]+)"', p.read_text()))
    checked = 0
    for p in pages:
        for href in re.findall(r'\bhref="([^"]+)"', p.read_text()):
            u = urlparse(html.unescape(href))
            if u.scheme or href.startswith("mailto:"):
                continue
            target = (p.parent / unquote(u.path)).resolve() if u.path else p.resolve()
            assert target.exists(), f"{p.name}: broken link {href}"
            if u.fragment and target.suffix == ".html":
                assert u.fragment in ids[target], f"{p.name}: broken anchor {href}"
            checked += 1
    assert checked > 100


def test_the_model_page_names_only_real_parameters():
    """Every bare lower-case name in code on the model page is a field of LearningParams or
    ReachParams (a renamed parameter must not leave the page behind)."""
    import dataclasses
    fields = {f.name for cls in (sr.LearningParams, sr.ReachParams) for f in dataclasses.fields(cls)}
    names = set(re.findall(r"`([a-z][a-z_]*)`", (ROOT / "docs" / "model.md").read_text()))
    assert len(names) >= 12
    assert names <= fields, names - fields
