"""Numba's disk cache: a guard against stale kernels, and a word when kernels compile.

Numba keys a cached kernel on its own source file only: a kernel in simulator.py that
calls one from planning.py or a controller keeps the old machine code after that file
changes (seen in development). We stamp each cache folder of this installation (its
``__pycache__`` folders, or its own folders under NUMBA_CACHE_DIR, before Numba first
writes there) with a hash of all its sources and clear the cached kernels there whenever
that hash changes. An installed release never changes, so there this costs one small
file read.

A controller registered from outside the package runs in copies of the loops of its own
(surereach.simulator.loops), named by `code_key`: a hash of the files its kernels come from,
so an edited controller compiles anew instead of running its old machine code.
"""

from __future__ import annotations

import hashlib
import inspect
import os
import types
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


def _kernel_files(functions) -> list[Path]:
    """The files defining `functions` (Numba dispatchers) and every Numba function they call
    by a global name or a module's attribute, transitively; the package's own and Numba's
    are left out (the package's are in the stamp above, Numba's version is in every index)."""
    import numba

    skip = (_HERE, Path(numba.__file__).resolve().parent)
    files, seen, todo = set(), set(), list(functions)
    while todo:
        py = getattr(todo.pop(), "py_func", None)
        if not isinstance(py, types.FunctionType) or id(py) in seen:
            continue
        seen.add(id(py))
        try:
            path = Path(inspect.getfile(py)).resolve()
        except TypeError:       # pragma: no cover - a function without a source file
            continue
        if any(path == d or d in path.parents for d in skip):
            continue
        files.add(path)
        names = set(py.__code__.co_names)
        for obj in [py.__globals__.get(n) for n in names] + [c.cell_contents for c in py.__closure__ or ()]:
            if isinstance(obj, types.ModuleType):
                todo += [getattr(obj, n, None) for n in names]
            else:
                todo.append(obj)
    return sorted(files)


def code_key(functions, config: type) -> tuple[str, str]:
    """(owner, version) naming the compiled loops of a controller from outside the package:
    owner a hash of its config class's module and name, version a hash of the source files
    of its kernels (see `_kernel_files`). Loops compiled under an older version of the same
    owner are stale; surereach.simulator.loops deletes them."""
    owner = hashlib.sha256(f"{config.__module__}.{config.__qualname__}".encode()).hexdigest()[:12]
    h = hashlib.sha256()
    for f in _kernel_files(functions):
        h.update(str(f).encode() + b"\0")
        try:
            h.update(f.read_bytes())
        except OSError:         # pragma: no cover - a source gone since import: compile anew
            h.update(os.urandom(16))
    return owner, h.hexdigest()[:16]


_ANNOUNCING: list = []
LONG = 3.0
"""A kernel whose compile (its callees' included) takes at least this many seconds is named
when it is done."""
HEARTBEAT = 10.0
"""While one compile goes on, say every this many seconds which kernel it is and how long it
has taken."""


def _kernel_name(ev) -> str:
    """The kernel a compile event is for: module and function (the loops' copies by their own name)."""
    d = ev.data.get("dispatcher") if isinstance(ev.data, dict) else None
    f = getattr(d, "py_func", None)
    if f is None:
        return "a kernel"
    return f"{f.__module__.rsplit('.', 1)[-1]}.{f.__qualname__}"


def announce_compiling(stream=None) -> None:
    """From now on, say on `stream` (default stderr) that Numba is compiling: once at the
    first compile, then, for each compile that takes long (its callees' included), every
    HEARTBEAT seconds which kernel it is and how long it has taken, and the kernel and its
    time when one took LONG seconds or more. The first run of an installation compiles for a
    minute or more; later runs load the kernels from the disk cache and say nothing.
    Idempotent."""
    import sys
    import threading
    import time
    from numba.core import event

    if _ANNOUNCING:
        return

    def write(text: str) -> None:
        from tqdm import tqdm
        tqdm.write(text, file=stream if stream is not None else sys.stderr)

    class Announcer(event.Listener):
        said = False
        depth = 0       # compiles nest (a kernel's callees); Numba's compiler lock serialises them

        def on_start(self, ev):
            if not self.said:
                self.said = True
                write("compiling kernels (first run only; later runs load them from the cache) ...")
            if self.depth == 0:
                self.name, self.t0, self.done = _kernel_name(ev), time.perf_counter(), threading.Event()
                threading.Thread(target=self._beat, args=(self.name, self.t0, self.done), daemon=True).start()
            self.depth += 1

        def _beat(self, name, t0, done):
            while not done.wait(HEARTBEAT):
                write(f"  still compiling {name} ({time.perf_counter() - t0:.0f} s) ...")

        def on_end(self, ev):
            self.depth -= 1
            if self.depth == 0:
                self.done.set()
                took = time.perf_counter() - self.t0
                if took >= LONG:
                    write(f"  compiled {self.name} in {took:.0f} s")

    _ANNOUNCING.append(Announcer())
    event.register("numba:compile", _ANNOUNCING[0])
