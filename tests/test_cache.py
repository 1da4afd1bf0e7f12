"""surereach._cache: the stale-kernel guard keeps a fresh cache and clears a stale one."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from surereach import _cache

# compiles (or loads) one small cached kernel; prints whether it was compiled
PROBE = """
import numpy as np
from numba.core.event import install_recorder
from surereach.geometry import distance
with install_recorder("numba:compile") as rec:
    distance(np.zeros(2), np.ones(2))
print("compiled" if rec.buffer else "loaded")
"""


def _probe(cache_dir: Path) -> str:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir)}
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
    return out.stdout.strip()


def _kernel_files(cache_dir: Path) -> list[Path]:
    return sorted(cache_dir.glob("*/geometry.distance-*"))


def test_a_fresh_numba_cache_dir_keeps_what_the_first_process_compiled(tmp_path):
    """The first process stamps this installation's folders under NUMBA_CACHE_DIR before
    Numba writes there, so the next process loads the kernels instead of clearing them."""
    cache = tmp_path / "numba-cache"
    assert _probe(cache) == "compiled"
    assert _kernel_files(cache)
    assert _probe(cache) == "loaded"


def test_a_stale_stamp_clears_the_kernels_and_other_installations_are_left_alone(tmp_path, monkeypatch):
    cache = tmp_path / "numba-cache"
    assert _probe(cache) == "compiled"
    mine = _kernel_files(cache)[0].parent
    other = cache / f"{mine.name.split('_')[0]}_{'0' * 40}"       # another checkout's folder
    other.mkdir()
    (other / "geometry.distance-170.py311.nbi").write_bytes(b"theirs")
    (mine / "surereach-sources.sha256").write_text("the sources of another version")

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))
    _cache.clear_stale_numba_cache()
    assert not list(mine.glob("*.nbi")) and not list(mine.glob("*.nbc"))
    assert (other / "geometry.distance-170.py311.nbi").read_bytes() == b"theirs"
    assert _probe(cache) == "compiled"

