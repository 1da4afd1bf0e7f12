"""surereach._inline: overloads inlined without a standalone compile, typed once per types."""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np
from numba.core.event import install_recorder
from numba.core.typing import templates

from surereach import simulator
from surereach._inline import inlined
from surereach.simulator import CONTINUE


def _compiled(rec) -> set:
    """The Python functions Numba compiled while `rec` recorded."""
    return {e.data["dispatcher"].py_func for _, e in rec.buffer if e.is_start}


def _count_typings(monkeypatch, stub) -> list:
    """Each time Numba's overload template types an implementation of `stub`."""
    calls = []
    original = templates._OverloadFunctionTemplate.generic

    def generic(self, args, kws):
        if getattr(self.key, "__func__", self.key) is stub:
            calls.append(tuple(args))
        return original(self, args, kws)
    monkeypatch.setattr(templates._OverloadFunctionTemplate, "generic", generic)
    return calls


def stub(x, y):
    raise NotImplementedError


@nb.njit
def _twice(x):
    return 2.0 * x


def _impl_float(x, y):
    s = 0.0
    for i in range(y.shape[0]):
        s += _twice(x) * y[i]
    return s


def _impl_int(x, y):
    return x + y.shape[0]


@inlined(stub)
def _ov_stub(x, y):
    return _impl_int if isinstance(x, nb.types.Integer) else _impl_float


def test_an_inlined_overload_picks_the_implementation_of_its_types_and_is_never_compiled_alone(monkeypatch):
    calls = _count_typings(monkeypatch, stub)

    @nb.njit
    def caller(x, n, y):
        # a loop-carried value whose type type inference revisits: Numba's overload types
        # the implementation again on each visit
        acc = x
        k = 0
        while k < n:
            acc = stub(acc, y)
            k += 1
        return acc, stub(3, y)

    y = np.arange(4.0)
    with install_recorder("numba:compile") as rec:
        got = caller(1.0, 3, y)
    want = 1.0
    for _ in range(3):
        want = 2.0 * want * y.sum()
    assert got == (want, 7)
    compiled = _compiled(rec)
    assert caller.py_func in compiled and _twice.py_func in compiled
    assert not {_impl_float, _impl_int} & compiled
    assert len(calls) == len(set(calls)), "an implementation was typed twice for the same types"
    assert len(set(calls)) == 2


def test_the_seam_inlines_a_controller_kernel_without_compiling_it_alone():
    """A controller's kernels are compiled only inside the loops that inline them."""
    class Cfg(NamedTuple):
        gain: float

    @nb.njit
    def command(q, pts, task, body, cfg, state, cmd):
        for j in range(cmd.shape[0]):
            cmd[j] = cfg.gain * (q[j] - pts[j])
        return CONTINUE

    @nb.njit
    def start(q, pts, task, body, cfg, state):
        state[0] = 1.0

    @nb.njit
    def loop(q, pts, cfg, state, cmd):
        simulator.controller_start(q, pts, 0, 0, cfg, state)
        return simulator.controller_command(q, pts, 0, 0, cfg, state, cmd)

    simulator.KERNELS[Cfg] = (start, command, start)
    try:
        q, pts, state, cmd = np.array([1.0, 2.0]), np.array([0.5, 0.0]), np.zeros(1), np.zeros(2)
        with install_recorder("numba:compile") as rec:
            assert loop(q, pts, Cfg(2.0), state, cmd) == CONTINUE
        np.testing.assert_array_equal(cmd, [1.0, 4.0])
        assert state[0] == 1.0
        compiled = _compiled(rec)
        assert loop.py_func in compiled
        assert not {start.py_func, command.py_func} & compiled
    finally:
        del simulator.KERNELS[Cfg]


def stub_elsewhere(x):
    raise NotImplementedError


def test_without_numbas_template_class_it_falls_back_to_numbas_overload(monkeypatch):
    """On a Numba whose internals differ, `inlined` is Numba's own inlining overload."""
    from surereach import _inline
    monkeypatch.setattr(_inline, "_OverloadFunctionTemplate", None)

    @_inline.inlined(stub_elsewhere)
    def _ov(x):
        return lambda x: x + 1.5

    @nb.njit
    def caller(x):
        return stub_elsewhere(x)

    assert caller(1.0) == 2.5
