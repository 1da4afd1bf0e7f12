"""Numba's disk cache: a guard against stale kernels, and a word when kernels compile.

Numba keys a cached kernel on its own source file only: a kernel in simulator.py that
calls one from planning.py or a controller keeps the old machine code after that file
changes (seen in development). We stamp each cache folder of the package with a hash of
all its sources and clear the cached kernels there whenever that hash changes. An
installed release never changes, so there this costs one small file read.

A controller registered from outside the package runs in loops that are never cached
(surereach.simulator.loops), so its kernels cannot go stale inside them.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_HERE = Path(__file__).resolve().parent


def _package_dirs() -> list[Path]:
    return [_HERE] + sorted(p for p in _HERE.iterdir() if p.is_dir() and (p / "__init__.py").is_file())


def _cache_dirs(pkg_dirs: list[Path]) -> list[Path]:
    dirs = [d / "__pycache__" for d in pkg_dirs]
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user and Path(user).is_dir():
        # Numba names these "<package dir name>_<hash of its path>".
        for d in pkg_dirs:
            dirs += [c for c in Path(user).glob(f"{d.name}_*") if c.is_dir()]
    return dirs


def _digest(files) -> str:
    h = hashlib.sha256()
    for src in files:
        h.update(str(src.name).encode())
        h.update(Path(src).read_bytes())
    return h.hexdigest()


def _refresh(dirs: list[Path], digest: str) -> None:
    for d in dirs:
        stamp = d / "surereach-sources.sha256"
        try:
            if stamp.is_file() and stamp.read_text() == digest:
                continue
            for f in list(d.glob("*.nbi")) + list(d.glob("*.nbc")):
                f.unlink(missing_ok=True)
            d.mkdir(parents=True, exist_ok=True)
            stamp.write_text(digest)
        except OSError:
            pass  # a read-only install caches nothing here, so nothing can go stale


def clear_stale_numba_cache() -> None:
    pkg = _package_dirs()
    digest = _digest(sorted(f for d in pkg for f in d.glob("*.py")))
    _refresh(_cache_dirs(pkg), digest)


_ANNOUNCING: list = []


def announce_compiling(stream=None) -> None:
    """From now on, say once, on `stream` (default stderr), that Numba is compiling: the
    first run of an installation compiles for a minute or more, silently otherwise; later
    runs load the kernels from the disk cache and say nothing. Idempotent."""
    import sys
    from numba.core import event

    if _ANNOUNCING:
        return

    class Announcer(event.Listener):
        said = False

        def on_start(self, ev):
            if not self.said:
                self.said = True
                from tqdm import tqdm
                tqdm.write("compiling kernels (first run only; later runs load them from the cache) ...",
                           file=stream if stream is not None else sys.stderr)

        def on_end(self, ev):
            pass

    _ANNOUNCING.append(Announcer())
    event.register("numba:compile", _ANNOUNCING[0])
