"""The documentation site (docs/): it builds with warnings as errors, its reference has every
public name with its docstring, no internal link or anchor is broken, and it works offline
(nothing loaded from another host; formulas typeset by the MathJax shipped with it)."""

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

pytestmark = pytest.mark.xdist_group("site")       # one build of the site (tests/conftest.py)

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
    assert len(notebooks) == 7
    times = {}
    for name in notebooks:
        m = re.search(rf"tutorials/{re.escape(name)} .*? force (\d+\.\d+) ✅", table)
        assert m, f"{name} not executed: {table}"
        times[name] = float(m.group(1))
        page = (site / "tutorials" / f"{name}.html").read_text()
        assert "cell_output" in page, name
    for name in ("learn-and-inspect", "reaching", "reacher", "constraints", "modules"):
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
    ReachParams or of a strategy's or controller's own (a renamed parameter must not leave the
    page behind)."""
    import dataclasses
    fields = {f.name for cls in (sr.LearningParams, sr.ReachParams) for f in dataclasses.fields(cls)}
    for cls in (sr.LearningParams, sr.ReachParams):           # the components' own parameters
        fields |= {f.name for e in cls._registry().values() for f in dataclasses.fields(e.params)}
    names = set(re.findall(r"`([a-z][a-z_]*)`", (ROOT / "docs" / "model.md").read_text()))
    assert len(names) >= 12
    assert names <= fields, names - fields


def test_no_page_loads_anything_from_another_host(site):
    """Scripts, styles, images and frames of every page come with the site (MathJax too)."""
    pages = list(site.rglob("*.html"))
    assert len(pages) > 10
    for page in pages:
        for tag, url in re.findall(r'<(script|link|img|iframe|source|audio|video)\b[^>]*?\b(?:src|href)="([^"]+)"',
                                   page.read_text()):
            assert not re.match(r"(https?:)?//", url), (page.name, tag, url)
    for sheet in site.rglob("*.css"):
        assert not re.search(r"(url\(|@import)\s*['\"]?(https?:)?//", sheet.read_text()), sheet.name


def test_formulas_render_offline(site):
    """The model page's formulas typeset in a browser that may fetch nothing from elsewhere."""
    import functools
    import http.server
    import threading
    from test_explore import chromium_path
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is part of the test extra")
    path = chromium_path()
    if path is None:
        pytest.skip("no Chromium on this machine and no way to install it (apt-get as root)")
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    handler.log_message = lambda *args: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    local = f"http://127.0.0.1:{server.server_address[1]}/"
    elsewhere = []
    try:
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=path, args=["--no-sandbox"])
            page = browser.new_page()

            def route(r):
                if r.request.url.startswith(local):
                    r.continue_()
                else:
                    elsewhere.append(r.request.url)
                    r.abort()
            page.route("**/*", route)
            page.goto(local + "model.html")
            page.wait_for_selector("mjx-container", timeout=30_000)
            n = page.evaluate("document.querySelectorAll('mjx-container').length")
            raw = page.evaluate("document.querySelectorAll('.math:not(:has(mjx-container))').length")
            browser.close()
    finally:
        server.shutdown()
    assert n >= 3 and raw == 0 and elsewhere == [], (n, raw, elsewhere)
