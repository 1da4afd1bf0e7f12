"""Overloads that are always inlined, typed once and never compiled on their own.

The controller seam (surereach.simulator) and the nearest-node index (surereach.nearest)
resolve a stub, at compile time, to the implementation for its arguments' types, and
inline that implementation's typed code into the caller. Numba's ``overload(...,
inline="always")`` does the same, but first compiles each implementation standalone down
to machine code it never uses (to check it compiles), and types the implementation again
each time type inference revisits the call. For the straight controller that was a
quarter of its loops' first compile (measured with Numba's compile events). `inlined`
registers the same template without either: the inlined code, and so every result and
the speed of every run, is the same (the optimised LLVM IR of the loops is identical
but for the names Numba numbers).

It builds on Numba's overload template class; where that is not there (another Numba
than the ones tested), it falls back to ``numba.extending.overload``, which is only
slower to compile.
"""

from __future__ import annotations

import inspect

import numba as nb
from numba.extending import overload

try:
    from numba.core import targetconfig, types
    from numba.core.errors import TypingError
    from numba.core.typing.templates import (_OverloadFunctionTemplate, infer, infer_global,
                                             make_overload_template)
except ImportError:        # pragma: no cover - another Numba's internals
    _OverloadFunctionTemplate = None

__all__ = ["inlined"]


if _OverloadFunctionTemplate is not None:
    class _InlinedOnly(_OverloadFunctionTemplate):
        """Numba's overload template, for implementations that are only ever inlined."""

        _typed: dict

        def _build_impl(self, cache_key, args, kws):
            try:
                inspect.signature(self._overload_func).bind(*args, **kws)
            except TypeError as e:
                raise TypingError(str(e)) from e
            pyfunc = self._overload_func(*args, **kws)
            if pyfunc is None:
                self._impl_cache[cache_key] = None, None
                return None, None
            disp = nb.njit(**self._jit_options)(pyfunc)
            # typed for inlining only: Numba would compile it here, and again when the
            # template looks up its signature
            disp._can_compile = False
            self._impl_cache[cache_key] = disp, args
            return disp, args

        def generic(self, args, kws):
            # the inlined code depends on the argument types alone: type it once per types
            key = self.context, tuple(args), tuple(kws.items()), targetconfig.ConfigStack.top_or_none()
            if key not in self._typed:
                self._typed[key] = super().generic(args, kws)
            return self._typed[key]


def inlined(stub):
    """``numba.extending.overload(stub, inline="always")``, without the standalone compile
    and the repeated typing of each implementation (see the module)."""
    if _OverloadFunctionTemplate is None:
        return overload(stub, inline="always")

    def decorate(overload_func):
        base = make_overload_template(stub, overload_func, {"no_cpython_wrapper": True}, True, "always")
        fields = {k: v for k, v in vars(base).items() if not k.startswith("__")}
        template = type(base)(base.__name__, (_InlinedOnly,), {**fields, "_typed": {}})
        infer(template)
        infer_global(stub, types.Function(template))
        return overload_func
    return decorate
