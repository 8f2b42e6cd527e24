"""Compiled kernels of the runtime: numba's nopython mode, for the few hot loops whose numpy
form is many small array calls (docs/execution.md, "Compiled kernels"). A kernel computes
exactly what the numpy code it replaces computes, operation for operation, so runs stay the
same bit for bit; tests/test_kernels.py compares each with its numpy form. Compiled code is
kept on disk (numba's cache, beside the module or in the user's cache folder), so only the
first run on a machine pays for the compilation. NUMBA_DISABLE_JIT=1 runs the kernels as
plain Python (slow; for debugging)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., Any])


def kernel(fn: F) -> F:
    """fn compiled in nopython mode at its first call, cached on disk, without the GIL (so
    the helper thread of runtime/spatial.py can run one while the main thread works)."""
    return cast(F, numba.njit(cache=True, nogil=True)(fn))
