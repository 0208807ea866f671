"""The public compiled kernels: what a plugin may call from its own ``@njit`` code or per epoch.

These are the kernels fusionkit's own builtins use. Each name is the numba dispatcher itself
(compiled for a signature on its first call, cached per user), so a plugin's own ``@njit``
code may call ``kernels.fill_system(...)`` like any other compiled function, and Python
callers hold no wrapper in their hot path; with ``FUSIONKIT_JIT=0`` it is the same source as
plain Python. Names resolve on first access (that access imports numba): look them up where
they are used (``kernels.fill_system`` inside your function or ``kernels()``), not at import
time, if your plugin should load without numba's import cost. Plugins import them from here
or as ``fusionkit.plugin.kernels``; ``fusionkit._jit`` is private. Every array is float64 and
C-contiguous; shapes and units are in each kernel's docstring. The 15-state layout of the
system kernels is that of :mod:`fusionkit.nav.errormodel`
(``dVn dVe dVd phiN phiE phiD wdrN wdrE wdrD dlat dlon dh BN BE BD``).

Error-state system (eq. 9)
    ``fill_system(F, Qc, nav, f_n, noise_pack, vertical_gain, body_frame, full)``: the
    continuous ``F`` and ``Qc`` (15, 15), in place.
    ``discretize_taylor(F, Qc, dt, order) -> (Phi, Qd, S)``: Taylor series of the transition,
    process noise and input integral.
Filter
    ``epoch_step(x, P, Phi, Qd, L, u, z, H, R, gate) -> (x, P, shock, accepted)``: predict,
    gate (eq. 12) and Joseph-form update in one call.
    ``correct_nav(nav, x) -> nav``: eqs. 14-15 and the tilt reset (a new (10,)).
Navigation loop
    ``dcm_from_quat1(q) -> dcm_nb`` (3, 3); ``compensate_increments(...)``, ``epoch_prep(...)``,
    ``reset_core_states(x, gyro_cal, acc_cal)`` (the 15-state reset feedback, in place).
Mechanization
    ``propagate_kernel(...)``: the dual-rate quaternion strapdown of eqs. 1-6.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the real objects are resolved lazily by __getattr__ (numba dispatchers)
    from fusionkit._jit.kalman import correct_nav, discretize_taylor, epoch_step, fill_system
    from fusionkit._jit.navigator import compensate_increments, dcm_from_quat1, epoch_prep, reset_core_states
    from fusionkit._jit.strapdown import propagate_kernel

__all__ = [
    "fill_system",
    "discretize_taylor",
    "epoch_step",
    "correct_nav",
    "dcm_from_quat1",
    "compensate_increments",
    "epoch_prep",
    "reset_core_states",
    "propagate_kernel",
]

#: Where each public kernel lives (private modules).
_HOME = {
    "fill_system": "fusionkit._jit.kalman",
    "discretize_taylor": "fusionkit._jit.kalman",
    "epoch_step": "fusionkit._jit.kalman",
    "correct_nav": "fusionkit._jit.kalman",
    "dcm_from_quat1": "fusionkit._jit.navigator",
    "compensate_increments": "fusionkit._jit.navigator",
    "epoch_prep": "fusionkit._jit.navigator",
    "reset_core_states": "fusionkit._jit.navigator",
    "propagate_kernel": "fusionkit._jit.strapdown",
}


def __getattr__(name: str) -> Any:
    """The kernel ``name``: its numba dispatcher (the plain function with ``FUSIONKIT_JIT=0``)."""
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    obj = getattr(importlib.import_module(home), name)
    make = getattr(obj, "dispatcher", None)  # fusionkit._jit.njit's lazy wrapper
    if make is not None:
        obj = make()
    globals()[name] = obj  # resolved once
    return obj


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
