"""How many threads learning and batch evaluation use.

Their kernels release the GIL, so independent stages (learning: the posture and location
networks, the forward model, the mappings; evaluation: groups of trials) run in threads
at once. Results never depend on the number of threads, bit for bit: each stage or trial
computes exactly what it would alone.

The default is the CPUs this process may use. ``with surereach.threads(1):`` sets it for
a block (the experiment runner does, since it keeps one worker process per CPU busy);
an explicit ``threads=`` argument wins over both.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
from collections.abc import Iterator

from .validation import check_int

__all__ = ["threads", "resolve_threads"]

_THREADS: contextvars.ContextVar[int | None] = contextvars.ContextVar("surereach_threads", default=None)


def available_cpus() -> int:
    """The CPUs this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return max(len(os.sched_getaffinity(0)), 1)
    return os.cpu_count() or 1


@contextlib.contextmanager
def threads(n: int) -> Iterator[None]:
    """Use at most n threads for learning and evaluation inside the block."""
    token = _THREADS.set(check_int("threads", n, 1))
    try:
        yield
    finally:
        _THREADS.reset(token)


def resolve_threads(n: int | None, useful: int) -> int:
    """The threads to run with: n if given (checked), else the block's setting or the
    available CPUs, never more than the `useful` independent pieces of work."""
    if n is not None:
        n = check_int("threads", n, 1)
    else:
        n = _THREADS.get() or available_cpus()
    return max(1, min(n, useful))
