"""Private home of the compiled (numba) kernels.

Every accelerated kernel lives in a submodule of this package and has a
plain-numpy twin in the public module that calls it; tests hold the two equal.
``FUSIONKIT_JIT=0`` in the environment selects the plain path everywhere.
numba is imported lazily, on the first call of a decorated function, so that
``import fusionkit`` stays fast.

Kernels may call kernels
------------------------
:func:`njit` returns a :class:`LazyKernel`. numba types any object with a
``_numba_type_`` attribute by that attribute, and a lazy kernel's is the type of
its dispatcher (created, and numba imported, at that moment). So a kernel can call
another ``@njit`` kernel however it reaches it (a global of its own module, a name
imported from another module, ``module.kernel``, a plugin's module that imported a
fusionkit kernel), before either has ever been called; the callee is compiled into
the caller. With ``FUSIONKIT_JIT=0`` the plain functions simply call each other.

Cache directory
---------------
``cache=True`` would write numba's cache next to the sources (inside an installed
package, where leftovers break later installs). Before numba is first imported,
``NUMBA_CACHE_DIR`` is set to :func:`cache_dir` unless the user has set it:
``$FUSIONKIT_CACHE_DIR``, else ``$XDG_CACHE_HOME/fusionkit/numba``, else
``~/.cache/fusionkit/numba``.
"""

from __future__ import annotations

import functools
import os
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

_LOCK = threading.RLock()

#: True when compiled kernels are used (``FUSIONKIT_JIT`` unset or not "0").
JIT_ENABLED: bool = os.environ.get("FUSIONKIT_JIT", "1") not in ("0", "false", "no")


def path_name() -> str:
    """Name of the kernel path in use: ``"numba"`` or ``"numpy"``."""
    return "numba" if JIT_ENABLED else "numpy"


def cache_dir() -> Path:
    """Where numba's cache goes (unless ``NUMBA_CACHE_DIR`` is set): a per-user directory.

    ``$FUSIONKIT_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/fusionkit/numba`` (an absolute
    ``XDG_CACHE_HOME`` only, as the XDG spec says), else ``~/.cache/fusionkit/numba``.
    """
    own = os.environ.get("FUSIONKIT_CACHE_DIR")
    if own:
        return Path(own).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"
    return base / "fusionkit" / "numba"


def ensure_numba() -> None:
    """Load numba now (with the cache directory set) when the compiled path is on: the navigator
    calls it before it asks an error model for its kernels, so that ``fusionkit.kernels`` hands
    out the dispatchers themselves."""
    if JIT_ENABLED:
        _import_numba()


#: Seconds spent importing numba and inside numba's compiler lock (compiling kernels or
#: loading them from the cache), for the ``timing`` block of a run's report.
JIT_SECONDS: dict[str, float] = {"import_s": 0.0, "compile_or_load_s": 0.0}


#: The clock of the timing figures: wall time, or this process's CPU time with
#: ``FUSIONKIT_TIMING_CLOCK=cpu`` (steadier on a shared machine).
TIMING_CLOCK: str = "cpu" if os.environ.get("FUSIONKIT_TIMING_CLOCK") == "cpu" else "wall"
clock: Callable[[], float] = time.process_time if TIMING_CLOCK == "cpu" else time.perf_counter


def jit_seconds() -> float:
    """Seconds spent so far importing numba and compiling or loading kernels (this process)."""
    return JIT_SECONDS["import_s"] + JIT_SECONDS["compile_or_load_s"]


class _LockTimer:
    """numba event listener: wall time inside numba's (re-entrant) compiler lock."""

    def __init__(self) -> None:
        self.depth = 0
        self.t0 = 0.0

    def on_start(self, event: Any) -> None:
        if self.depth == 0:
            self.t0 = clock()
        self.depth += 1

    def on_end(self, event: Any) -> None:
        self.depth -= 1
        if self.depth == 0:
            JIT_SECONDS["compile_or_load_s"] += clock() - self.t0


def _import_numba() -> Any:
    """numba, imported with its cache directed to :func:`cache_dir` (a user's own
    ``NUMBA_CACHE_DIR`` is left alone)."""
    if "numba" not in sys.modules and not os.environ.get("NUMBA_CACHE_DIR"):
        os.environ["NUMBA_CACHE_DIR"] = str(cache_dir())
    first = "numba" not in sys.modules
    t0 = clock()
    import numba

    if first:
        JIT_SECONDS["import_s"] += clock() - t0
        from numba.core import event

        timer = _LockTimer()
        listener = type("_FkLockListener", (event.Listener,), {
            "on_start": lambda self, ev: timer.on_start(ev),
            "on_end": lambda self, ev: timer.on_end(ev),
        })()
        event.register("numba:compiler_lock", listener)

    if not getattr(numba.config, "CACHE_DIR", "") and not os.environ.get("NUMBA_CACHE_DIR"):
        # numba was imported before us, without a cache directory: set it for our kernels
        numba.config.CACHE_DIR = str(cache_dir())  # type: ignore[attr-defined]
    return numba


class LazyKernel:
    """A function to be compiled with ``numba.njit(cache=True, nogil=True)`` when first needed.

    First needed means first called from Python, or first seen by numba while it compiles
    another kernel that calls this one (through ``_numba_type_``). The Python source is
    ``py_func``. Once compiled, the module attribute that held this wrapper is replaced
    by the dispatcher itself, so callers that look the kernel up on its module
    (``_k.kernel(...)``) skip this Python layer.
    """

    def __init__(self, func: Callable[..., Any]) -> None:
        functools.update_wrapper(self, func)
        self.py_func = func
        self._dispatcher: Any = None

    def dispatcher(self) -> Any:
        """The numba dispatcher (created on the first request; numba imported then)."""
        if self._dispatcher is None:
            with _LOCK:
                if self._dispatcher is None:
                    numba = _import_numba()
                    self._dispatcher = numba.njit(cache=True, nogil=True)(self.py_func)
                    self._rebind()
        return self._dispatcher

    def _rebind(self) -> None:
        # The home module and the fusionkit modules that re-export the kernel under its name
        # (fusionkit.kernels, fusionkit._jit.navigator, ...): the same callable, minus a layer.
        name = self.py_func.__name__
        for modname, module in list(sys.modules.items()):
            if module is None or not (modname == self.py_func.__module__ or modname.startswith("fusionkit")):
                continue
            namespace = getattr(module, "__dict__", None)
            if namespace is not None and namespace.get(name) is self:
                namespace[name] = self._dispatcher

    @property
    def _numba_type_(self) -> Any:
        # numba's typeof() of any object with this attribute: compiling a kernel that calls
        # this one types (and links) the dispatcher
        return self.dispatcher()._numba_type_

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.dispatcher()(*args, **kwargs)

    def __reduce__(self) -> tuple[Any, ...]:
        return (_load_kernel, (self.py_func.__module__, self.py_func.__qualname__))

    def __repr__(self) -> str:
        return f"<lazy numba kernel {self.py_func.__module__}.{self.py_func.__qualname__}>"


def _load_kernel(module: str, qualname: str) -> Any:
    """Unpickle a kernel by reference (its module attribute: the wrapper or the dispatcher)."""
    import importlib

    obj: Any = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def plain(kernel: Callable[..., Any]) -> Callable[..., Any]:
    """The plain-Python source of an ``@njit`` kernel (``kernel.py_func``), on either path.

    A kernel that only does arithmetic and ``np.sqrt`` broadcasts over numpy arrays this way.
    """
    return kernel.py_func  # type: ignore[attr-defined,no-any-return]


def njit(func: F) -> F:
    """Compile ``func`` with ``numba.njit(cache=True, fastmath=False)`` lazily.

    The result may be called from Python or from another ``@njit`` kernel (see the module
    docstring). With ``FUSIONKIT_JIT=0`` the Python function is returned unchanged (with
    ``func.py_func = func``), so the same source runs (slowly) as plain Python/numpy: this is
    the reference the compiled path is tested against.
    """
    if not JIT_ENABLED:
        func.py_func = func  # type: ignore[attr-defined]
        return func
    return LazyKernel(func)  # type: ignore[return-value]
