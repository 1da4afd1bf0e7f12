"""Numba's disk cache: a guard against stale kernels, and a word when kernels compile.

Numba keys a cached kernel on its own source file only: a kernel in simulator.py that
calls one from planning.py or a controller keeps the old machine code after that file
changes (seen in development). We stamp each cache folder of this installation (its
``__pycache__`` folders, or its own folders under NUMBA_CACHE_DIR, before Numba first
writes there) with a hash of all its sources and clear the cached kernels there whenever
that hash changes. An installed release never changes, so there this costs one small
file read.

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


def _user_subdir(pkg_dir: Path) -> str:
    """The folder under NUMBA_CACHE_DIR where Numba caches the kernels of one package
    folder: "<folder name>_<sha1 of its absolute path>"."""
    try:
        from numba.core.caching import _CacheLocator
        return _CacheLocator.get_suitable_cache_subpath(str(pkg_dir / "__init__.py"))
    except (ImportError, AttributeError):   # pragma: no cover - another Numba's internals
        return f"{pkg_dir.name}_{hashlib.sha1(str(pkg_dir).encode()).hexdigest()}"


def _cache_dirs(pkg_dirs: list[Path]) -> list[Path]:
    dirs = [d / "__pycache__" for d in pkg_dirs]
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:
        # this installation's folders only (another one's have other hashes), stamped
        # before Numba first writes there: an unstamped folder counts as stale
        unresolved = Path(os.path.abspath(os.path.dirname(__file__)))
        for d in pkg_dirs:
            names = {_user_subdir(d), _user_subdir(unresolved / d.relative_to(_HERE))}
            dirs += [Path(user) / name for name in sorted(names)]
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
