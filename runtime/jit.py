"""Compiled kernels of the runtime: numba's nopython mode, for the few hot loops whose numpy
form is many small array calls (docs/execution.md, "Compiled kernels"). A kernel computes
exactly what the numpy code it replaces computes, operation for operation, so runs stay the
same bit for bit; tests/test_kernels.py compares each with its numpy form. Compiled code is
kept on disk (numba's cache, beside the module or in the user's cache folder), so only the
first run on a machine pays for the compilation. NUMBA_DISABLE_JIT=1 runs the kernels as
plain Python (slow; for debugging)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, TypeVar, cast

F = TypeVar("F", bound=Callable[..., Any])

#: Worlds of fewer agents run the numpy forms of the kernels (the same bits): there a tick
#: costs about the same either way (collisions are 5% of a 12-agent tick), and a process
#: that never calls a kernel does not import numba or load its cache, about 0.8 s of CPU
#: that a short run of a small team would not win back.
KERNEL_MIN_AGENTS = 48


class _Kernel:
    """A function compiled at its first call. numba itself is imported then, not when the
    runtime is: importing it costs about half a second, and loading the first compiled
    function of a process from the cache about as much again, which a command that never
    runs a kernel should not pay."""

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.fn = fn
        self.compiled: Callable[..., Any] | None = None
        self.lock = threading.Lock()
        self.__doc__ = fn.__doc__
        self.__name__ = fn.__name__

    def __call__(self, *args: Any) -> Any:
        compiled = self.compiled
        if compiled is None:
            compiled = self.compile()
        return compiled(*args)

    def compile(self) -> Callable[..., Any]:
        """The compiled function (compiled, or loaded from the cache, once per process)."""
        with self.lock:  # the helper thread of runtime/spatial.py may call a kernel too
            if self.compiled is None:
                import numba

                _let_kernels_call_kernels()
                self.compiled = numba.njit(cache=True, nogil=True)(self.fn)
            return self.compiled


_calls_taught = False


def _let_kernels_call_kernels() -> None:
    """Teach numba that a kernel met inside another kernel is its compiled function, so the
    kernels of runtime/contact_kernels.py can share their steps (once per process)."""
    global _calls_taught
    if _calls_taught:
        return
    import numba
    from numba.extending import typeof_impl

    @typeof_impl.register(_Kernel)
    def _typeof_kernel(val: _Kernel, c: Any) -> Any:
        return numba.typeof(val.compile())

    _calls_taught = True


def kernel(fn: F) -> F:
    """fn compiled in nopython mode at its first call, cached on disk, without the GIL (so
    the helper thread of runtime/spatial.py can run one while the main thread works)."""
    return cast(F, _Kernel(fn))
