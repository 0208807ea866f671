"""Private home of the compiled (numba) kernels.

Every accelerated kernel lives in a submodule of this package and has a
plain-numpy twin in the public module that calls it; tests hold the two equal.
``FUSIONKIT_JIT=0`` in the environment selects the plain path everywhere.
numba is imported lazily, on the first call of a decorated function, so that
``import fusionkit`` stays fast.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

#: True when compiled kernels are used (``FUSIONKIT_JIT`` unset or not "0").
JIT_ENABLED: bool = os.environ.get("FUSIONKIT_JIT", "1") not in ("0", "false", "no")


def path_name() -> str:
    """Name of the kernel path in use: ``"numba"`` or ``"numpy"``."""
    return "numba" if JIT_ENABLED else "numpy"


def njit(func: F) -> F:
    """Compile ``func`` with ``numba.njit(cache=True, fastmath=False)`` lazily.

    With ``FUSIONKIT_JIT=0`` the Python function is returned unchanged, so the
    same source runs (slowly) as plain Python/numpy: this is the reference the
    compiled path is tested against. ``wrapper.dispatcher()`` returns the numba
    dispatcher itself (what numba-compiled callers need; :mod:`fusionkit.kernels` hands
    out these).
    """
    if not JIT_ENABLED:
        return func
    compiled: list[Any] = []

    def dispatcher() -> Any:
        """The numba dispatcher of ``func``, created on the first request (imports numba)."""
        if not compiled:
            import sys

            import numba

            compiled.append(numba.njit(cache=True, nogil=True)(func))
            # callers that look the kernel up on its module (``_k.kernel(...)``) get the
            # dispatcher itself from now on: no Python wrapper in the hot path
            module = sys.modules.get(func.__module__)
            if module is not None and getattr(module, func.__name__, None) is wrapper:
                setattr(module, func.__name__, compiled[0])
        return compiled[0]

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        return (compiled[0] if compiled else dispatcher())(*args, **kwargs)

    wrapper.__name__ = func.__name__
    wrapper.__doc__ = func.__doc__
    wrapper.__wrapped__ = func  # type: ignore[attr-defined]
    wrapper.py_func = func  # type: ignore[attr-defined]
    wrapper.dispatcher = dispatcher  # type: ignore[attr-defined]
    return wrapper  # type: ignore[return-value]
