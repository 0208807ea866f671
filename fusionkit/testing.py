"""Contract checks and pytest fixtures for plugin authors.

The checks are plain functions (importable without pytest): each runs a
component through its interface the way the navigator does and raises
:class:`AssertionError` with a message that names the component and what is
wrong, e.g.::

    fusionkit.testing: aiding source 'baro' (BaroSource): H has shape (1, 14), expected (1, 15)
    = (len(z), model.n_states)

Checks
------
:func:`check_component_spec`   a registered record: slot, name, params model, factory
:func:`check_plugin`           every record a plugin module registers
:func:`check_aiding_source`    ``measure()`` returns ``None`` or a well-shaped ``(z, H, R)``; a
                               ``gnss`` source's ``fix()``, a ``damping`` source's
                               ``damping_measurement()``, declared stream and role
:func:`check_error_model`      matrix shapes, symmetric PSD noise, unit quaternion after ``correct``,
                               the navigation state names, ``kernels()`` equal to the methods
:func:`check_damping_policy`   finite non-negative gains, reproducible after ``reset()``
:func:`check_reader`           canonical columns, shapes, SI ranges, blocks that add up to the file

Helpers that build sensible inputs: :func:`nav_state`, :func:`imu_noise`,
:func:`build_context`, :func:`epoch_infos`, :func:`aiding_context`,
:func:`make_registry`, :func:`install_plugins`.

Fixtures
--------
With pytest installed this module is also a pytest plugin. List it in the
top-level ``conftest.py`` of your tests::

    pytest_plugins = ["fusionkit.testing"]

or import the fixtures you use into any ``conftest.py``::

    from fusionkit.testing import fk_nav_state, fk_noise  # noqa: F401

``fk_registry`` (a factory: ``fk_registry(plugins=[mod], install=True)``),
``fk_nav_state`` (10,), ``fk_noise`` (:class:`~fusionkit.plugin.ImuNoise`),
``fk_build_context`` (:class:`~fusionkit.plugin.BuildContext`),
``fk_epoch_infos`` (a sweep of :class:`~fusionkit.plugin.EpochInfo`),
``fk_error_model`` (the core's 15-state model).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fusionkit.plugin import (
    NAV_STATE_NAMES,
    SLOTS,
    STREAMS,
    AidingSource,
    Alignment,
    BuildContext,
    ComponentSpec,
    DampingPolicy,
    EpochContext,
    EpochInfo,
    ErrorModel,
    ErrorModelKernels,
    FilterEpochs,
    FilterHistory,
    Fix,
    ImuModel,
    ImuNoise,
    Measurement,
    Mechanization,
    Params,
    Reader,
    SmoothedEpochs,
    Smoother,
    StreamData,
)

__all__ = [
    "SLOT_INTERFACES",
    "check_component_spec",
    "check_plugin",
    "check_aiding_source",
    "check_error_model",
    "check_damping_policy",
    "check_reader",
    "check_smoother",
    "linear_history",
    "MemoryHistory",
    "nav_state",
    "imu_noise",
    "build_context",
    "epoch_infos",
    "aiding_context",
    "make_registry",
    "install_plugins",
]

#: The interface (ABC) a component of each slot must implement.
SLOT_INTERFACES: dict[str, type] = {
    "reader": Reader,
    "imu_model": ImuModel,
    "mechanization": Mechanization,
    "error_model": ErrorModel,
    "aiding": AidingSource,
    "damping": DampingPolicy,
    "alignment": Alignment,
    "smoother": Smoother,
}

#: Canonical columns per stream: name -> trailing shape (after the leading N axis).
STREAM_COLUMNS: dict[str, dict[str, tuple[int, ...]]] = {
    "imu": {"gyro_radps": (3,), "acc_mps2": (3,)},
    "gps": {"lat_rad": (), "lon_rad": (), "h_m": ()},
    "odometer": {"speed_mps": ()},
    "magnetometer": {"mag_uT": (3,)},
    "reference": {"lat_rad": (), "lon_rad": (), "h_m": (), "vel_n_mps": (3,), "rpy_rad": (3,)},
}

#: Optional canonical columns, checked for shape when present.
OPTIONAL_COLUMNS: dict[str, dict[str, tuple[int, ...]]] = {
    "gps": {
        "vel_n_mps": (3,),
        "sats": (),
        "pdop": (),
        "pos_std_m": (3,),
        "vel_std_mps": (3,),
        "quality": (),
    },
}

#: What an input stream's name looks like (it is a YAML key: ``inputs.<stream>``).
_STREAM_NAME = re.compile(r"[a-z][a-z0-9_]*")

#: Characters a component name may not contain: it is a YAML key and a ``--set`` path step.
_BAD_NAME_CHARS = frozenset(".[]=: \t\n")

#: Fields every input stream has (:class:`fusionkit.config.loader.StreamCommon`) plus the tag.
_STREAM_FIELDS = frozenset(
    {"format", "path", "mounting_rpy_deg", "lever_arm_m", "time_offset_s", "declination_deg"}
)

_PREFIX = "fusionkit.testing"


def _fail(what: str, message: str) -> None:
    raise AssertionError(f"{_PREFIX}: {what}: {message}")


def _label(kind: str, obj: Any, name: str | None) -> str:
    cls = type(obj).__name__
    return f"{kind} {name!r} ({cls})" if name else f"{kind} {cls}"


def _is_symmetric(a: np.ndarray) -> bool:
    scale = max(1.0, float(np.max(np.abs(a))))
    return bool(np.allclose(a, a.T, rtol=1e-9, atol=1e-12 * scale))


def _min_eig(a: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(0.5 * (a + a.T)).min())


def _check_psd(what: str, label: str, a: np.ndarray) -> None:
    if not _is_symmetric(a):
        _fail(
            what,
            f"{label} is not symmetric (max |{label} - {label}.T| = {np.max(np.abs(a - a.T)):.3g})",
        )
    scale = max(float(np.max(np.abs(np.diag(a)))), 1e-300)
    lam = _min_eig(a)
    if lam < -1e-9 * scale:
        _fail(what, f"{label} is not positive semi-definite (smallest eigenvalue {lam:.3g})")


def _as_array(what: str, label: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    if not isinstance(value, np.ndarray):
        _fail(what, f"{label} is a {type(value).__name__}, expected a numpy array of shape {shape}")
    if value.shape != shape:
        _fail(what, f"{label} has shape {value.shape}, expected {shape}")
    if not np.issubdtype(value.dtype, np.floating):
        _fail(what, f"{label} has dtype {value.dtype}, expected float64")
    if not np.all(np.isfinite(value)):
        _fail(what, f"{label} has non-finite entries")
    return value


# --- sensible inputs -------------------------------------------------------------------------------
def nav_state(
    lat_deg: float = 45.0,
    lon_deg: float = 15.0,
    h_m: float = 120.0,
    vel_n_mps: Sequence[float] = (8.0, 6.0, -0.1),
    rpy_deg: Sequence[float] = (1.0, -2.0, 36.87),
) -> np.ndarray:
    """A navigation state (10,) ``[lat, lon, h, vn, ve, vd, qw, qx, qy, qz]`` of a car driving
    north-east at 10 m/s, slightly tilted (SI, radians, unit quaternion)."""
    from fusionkit.nav.attitude import quat_from_euler

    q = np.asarray(quat_from_euler(np.radians(np.asarray(rpy_deg, dtype=np.float64))), dtype=np.float64)
    return np.concatenate(
        (
            [math.radians(lat_deg), math.radians(lon_deg), float(h_m)],
            np.asarray(vel_n_mps, float),
            q,
        )
    ).astype(np.float64)


def imu_noise(**overrides: Any) -> ImuNoise:
    """:class:`~fusionkit.plugin.ImuNoise` of a consumer MEMS IMU (built by the core's spec model).

    Keyword arguments override :class:`fusionkit.nav.sensors.ImuSpec` fields
    (``arw_deg_per_sqrt_h=0.1``).
    """
    from fusionkit.nav.sensors import ImuSpec

    fields: dict[str, Any] = {
        "arw_deg_per_sqrt_h": 0.3,
        "vrw_mps_per_sqrt_h": 0.06,
        "gyro_bias_deg_per_h": 10.0,
        "acc_bias_mg": 2.0,
        "gyro_gm_std_deg_per_h": 5.0,
        "gyro_gm_corr_time_s": 300.0,
        "gyro_rw_deg_per_h_per_sqrt_h": 0.5,
        "acc_rw_mg_per_sqrt_h": 0.02,
    }
    fields.update(overrides)
    return ImuSpec(**fields).noise()


def build_context(base_dir: Path | str | None = None, seed: int = 0, **facts: Any) -> BuildContext:
    """A :class:`~fusionkit.plugin.BuildContext` with the default ``sensors`` section
    (GPS 2 m / 0.1 m/s, odometer 0.05 m/s); ``facts`` set its other fields
    (``stream``, ``lever_arm_m``, ``declination_deg``, ``min_sats`` (default 4), ``max_pdop`` (10))."""
    from fusionkit.nav.sensors import SensorsSpec

    sensors = SensorsSpec.model_validate(
        {"gps": {"pos_std_m": 2.0, "vel_std_mps": 0.1}, "odometer": {"speed_std_mps": 0.05}}
    )
    fields: dict[str, Any] = {"min_sats": 4, "max_pdop": 10.0}
    fields.update(facts)
    if "lever_arm_m" in fields:
        fields["lever_arm_m"] = tuple(float(v) for v in fields["lever_arm_m"])
    return BuildContext(
        sensors=sensors, base_dir=Path(base_dir) if base_dir is not None else Path.cwd(), seed=seed, **fields
    )


def epoch_infos(dt: float = 1.0) -> list[EpochInfo]:
    """A sweep of damping-policy inputs: FINE, NAV, PRED; still, cruising, braking, turning."""
    out = []
    t = 0.0
    for mode, gps in (("FINE", True), ("NAV", True), ("PRED", False), ("NAV", True)):
        for f_h, turn, speed in (
            (0.0, 0.0, 0.0),
            (0.05, 0.001, 15.0),
            (2.5, 0.02, 10.0),
            (4.0, 0.4, 8.0),
        ):
            t += dt
            out.append(EpochInfo(t, mode, gps, f_h, 1.3 * f_h, turn, speed, dt))
    return out


def aiding_context(nav: np.ndarray, mode: str = "NAV", t: float = 200.0, **extra: Any) -> EpochContext:
    """The per-epoch :class:`~fusionkit.plugin.EpochContext` the navigator hands to
    :meth:`AidingSource.measure`: ``dcm_nb`` of ``nav``, a small turn rate, a gentle
    acceleration; ``extra`` replaces fields (``stationary=True``, ``dt_extrap=0.1``)."""
    from fusionkit.nav.attitude import dcm_from_quat

    dcm_nb = np.asarray(dcm_from_quat(nav[6:10]), dtype=np.float64)
    ctx = EpochContext(
        t=float(t),
        mode=mode,
        dcm_nb=dcm_nb,
        stationary=False,
        omega_ib_b=np.array([0.001, -0.002, 0.01]),
        f_b=dcm_nb.T @ np.array([0.3, 0.1, -9.806]),
        dt_extrap=0.0,
    )
    for key, value in extra.items():
        setattr(ctx, key, value)
    return ctx


def make_registry(plugins: Sequence[Any] | None = None, disable: Iterable[str] = ()) -> Any:
    """A fresh :class:`fusionkit.manager.Registry`: of ``plugins`` only, or of the installed
    entry points when ``plugins`` is None (not the cached one)."""
    from fusionkit.manager import Registry, get_plugin_manager

    return Registry(get_plugin_manager(plugins=plugins, disable=disable))


def install_plugins(plugins: Sequence[Any], setattr_: Callable[..., Any] | None = None) -> Callable[[], None]:
    """Make ``plugins`` the installed set seen by :func:`fusionkit.config.loader.load_config` and the CLI.

    Replaces the registry cache of :mod:`fusionkit.manager` (``plugins.disable`` and
    ``--disable`` still apply). ``setattr_`` is ``monkeypatch.setattr`` under pytest
    (undone at teardown); without it the returned function undoes the change.
    """
    from fusionkit import manager

    built: dict[frozenset[str], Any] = {}

    def cached(disable: frozenset[str]) -> Any:
        if disable not in built:
            built[disable] = manager.Registry(manager.get_plugin_manager(plugins=plugins, disable=disable))
        return built[disable]

    cached.cache_clear = built.clear  # type: ignore[attr-defined]
    original = manager._cached_registry
    if setattr_ is not None:
        setattr_(manager, "_cached_registry", cached)
    else:
        manager._cached_registry = cached  # type: ignore[assignment]

    def undo() -> None:
        manager._cached_registry = original  # type: ignore[assignment]

    return undo


# --- component records -------------------------------------------------------------------------------
def check_component_spec(spec: Any, ctx: BuildContext | None = None, provider: str | None = None) -> Any:
    """Check one registered record and build its component with default params.

    Checks: a :class:`~fusionkit.plugin.ComponentSpec`; ``slot`` in :data:`~fusionkit.plugin.SLOTS`;
    ``name`` usable as a YAML key and a ``--set`` path step; ``params`` a subclass of
    :class:`~fusionkit.plugin.Params` that forbids unknown keys, does not declare the
    ``name`` tag (nor, for readers, the stream fields), constructs from defaults alone
    and has a JSON Schema; ``summary`` one non-empty line; ``factory(params(), ctx)``
    returns an instance of the slot's interface (:data:`SLOT_INTERFACES`).

    Returns
    -------
    The component built with default params.
    """
    who = f"component {getattr(spec, 'slot', '?')}/{getattr(spec, 'name', '?')!r}"
    if provider:
        who += f" of {provider}"
    if not isinstance(spec, ComponentSpec):
        _fail(who, f"registered a {type(spec).__name__}, expected fusionkit.plugin.ComponentSpec")
    if spec.slot not in SLOTS:
        _fail(who, f"slot {spec.slot!r} is not one of {', '.join(SLOTS)}")
    if not isinstance(spec.name, str) or not spec.name or set(spec.name) & _BAD_NAME_CHARS:
        _fail(who, f"name {spec.name!r} must be a non-empty string without any of . [ ] = : or spaces")
    if not isinstance(spec.summary, str) or not spec.summary.strip() or "\n" in spec.summary:
        _fail(
            who,
            f"summary {spec.summary!r} must be one non-empty line (shown by `fusionkit plugins`)",
        )
    if not (isinstance(spec.params, type) and issubclass(spec.params, Params)):
        _fail(who, f"params is {spec.params!r}, expected a subclass of fusionkit.plugin.Params")
    if spec.params.model_config.get("extra") != "forbid":
        _fail(who, f"params model {spec.params.__name__} must forbid unknown keys (extra='forbid')")
    fields = set(spec.params.model_fields)
    if "name" in fields:
        _fail(
            who,
            f"params model {spec.params.__name__} declares 'name'; the registry adds that tag itself",
        )
    if spec.slot == "reader" and fields & _STREAM_FIELDS:
        _fail(
            who,
            f"reader params {spec.params.__name__} declare {sorted(fields & _STREAM_FIELDS)}, "
            "which every stream already has (fusionkit.config.loader.StreamCommon)",
        )
    try:
        params = spec.params()
    except Exception as exc:  # noqa: BLE001 - reported as a contract failure
        _fail(
            who,
            f"params model {spec.params.__name__} does not construct from defaults "
            f"(a config may omit params): {type(exc).__name__}: {str(exc).splitlines()[0]}",
        )
    try:
        spec.params.model_json_schema()
    except Exception as exc:  # noqa: BLE001
        _fail(
            who,
            f"params model {spec.params.__name__} has no JSON Schema (`fusionkit schema` needs one): "
            f"{type(exc).__name__}: {exc}",
        )
    if not callable(spec.factory):
        _fail(who, f"factory {spec.factory!r} is not callable")
    ctx = ctx if ctx is not None else build_context()
    try:
        component = spec.factory(params, ctx)
    except Exception as exc:  # noqa: BLE001
        _fail(who, f"factory(params(), ctx) raised {type(exc).__name__}: {exc}")
    interface = SLOT_INTERFACES[spec.slot]
    if not isinstance(component, interface):
        _fail(
            who,
            f"factory returned a {type(component).__name__}, expected an instance of "
            f"fusionkit.plugin.{interface.__name__}",
        )
    if spec.slot == "aiding":
        stream = component.stream
        if stream == "reference" or not (stream == "" or _STREAM_NAME.fullmatch(str(stream))):
            _fail(
                who,
                f"stream {stream!r} is not an input stream name: one of {', '.join(STREAMS[:-1])}, a "
                "stream a reader declares (lowercase, [a-z][a-z0-9_]*), or '' for pseudo-measurements",
            )
        declared = getattr(spec.factory, "stream", "")
        if declared != stream:
            _fail(
                who,
                f"the factory declares stream {declared!r} but builds a source of stream {stream!r}: the "
                "engine binds the stream before the source exists, so register the class itself",
            )
        if getattr(component, "role", "update") not in ("update", "damping"):
            _fail(who, f"role {component.role!r}, expected 'update' or 'damping'")
    return component


def check_plugin(plugin: Any, ctx: BuildContext | None = None) -> list[ComponentSpec]:
    """Register ``plugin`` (a module or object with hook implementations) alone and
    check every record it returns with :func:`check_component_spec`."""
    name = getattr(plugin, "__name__", type(plugin).__name__)
    registry = make_registry(plugins=[(name, plugin)])
    specs = [spec for spec, _ in registry.specs()]
    if not specs:
        _fail(
            f"plugin {name}",
            "registers no components (fusionkit_register_components returned nothing)",
        )
    for spec in specs:
        check_component_spec(spec, ctx, provider=f"plugin {name}")
    return specs


# --- aiding sources ---------------------------------------------------------------------------------
def check_aiding_source(
    src: AidingSource,
    model: ErrorModel,
    nav: np.ndarray,
    ctx: EpochContext | dict[str, Any],
    k: int = 0,
    name: str | None = None,
) -> Measurement | None:
    """Call the source the way the navigator does and check what comes back.

    Checks: the declarations (``stream`` a string, ``role`` ``update`` or ``damping``,
    ``gnss`` a bool; a ``gnss`` source consumes a stream and has epochs); ``epochs()``
    ``None`` or a sorted 1-D array of finite times; ``measure(k, nav, model, ctx)`` ``None``
    or a :class:`~fusionkit.plugin.Measurement` with ``z`` (m,), ``H`` (m, n) with
    ``n = model.n_states``, ``R`` (m, m) symmetric positive semi-definite, everything finite
    float, ``m >= 1``, ``source`` a string, ``t`` finite; ``nav`` and the ``ctx`` arrays
    unchanged (the navigator reuses them). A ``gnss`` source: ``fix(k)`` ``None`` or a
    :class:`~fusionkit.plugin.Fix` of finite position, (3,) variances > 0 and lever arm.
    A ``damping`` source: it implements ``damping_measurement`` (the navigator has no other
    way to get its signal), which returns ``None`` or ``z`` (2,), ``H`` (2, n), ``R`` (2, 2).
    ``standstill_thresholds()`` ``None`` or two positive floats.

    Returns
    -------
    The measurement of ``measure()`` (or None) for further checks of its values.
    """
    who = _label("aiding source", src, name)
    if not isinstance(src, AidingSource):
        _fail(who, "is not a fusionkit.plugin.AidingSource")
    if isinstance(ctx, dict):
        ctx = EpochContext(**ctx)
    if not isinstance(src.stream, str):
        _fail(who, f"stream is {src.stream!r}, expected the name of an input stream or ''")
    if src.stream == "reference":
        _fail(who, "stream 'reference' is the truth for scoring; no source may consume it")
    if src.role not in ("update", "damping"):
        _fail(who, f"role is {src.role!r}, expected 'update' or 'damping'")
    if not isinstance(src.gnss, bool):
        _fail(who, f"gnss is {src.gnss!r}, expected True or False")
    epochs = src.epochs()
    if epochs is not None:
        ep = np.asarray(epochs)
        if ep.ndim != 1 or not np.issubdtype(ep.dtype, np.number) or not np.all(np.isfinite(ep)):
            _fail(who, f"epochs() returned {ep.dtype} of shape {ep.shape}, expected finite times (N,)")
        if np.any(np.diff(ep) < 0):
            _fail(who, "epochs() are not sorted")
    if src.gnss and (not src.stream or epochs is None):
        _fail(who, "gnss = True, but the source has no stream or no epochs(): a GNSS receiver has both")
    th = src.standstill_thresholds()
    if th is not None:
        if not (isinstance(th, tuple) and len(th) == 2 and all(float(v) > 0 for v in th)):
            _fail(who, f"standstill_thresholds() returned {th!r}, expected (gyro_radps, acc_mps2) > 0")
    nav_before = np.array(nav, dtype=np.float64, copy=True)
    arrays = ("dcm_nb", "omega_ib_b", "f_b")
    ctx_before = {key: np.array(getattr(ctx, key), copy=True) for key in arrays}

    def unchanged(what: str) -> None:
        if not np.array_equal(nav, nav_before):
            _fail(who, f"{what} modified nav in place; copy it first")
        for key, before in ctx_before.items():
            if not np.array_equal(getattr(ctx, key), before):
                _fail(who, f"{what} modified ctx.{key} in place")

    n = int(model.n_states)
    if src.role == "damping":
        if type(src).damping_measurement is AidingSource.damping_measurement:
            _fail(
                who,
                "role is 'damping' but damping_measurement() is not implemented: "
                "the navigator gets a damping source's signal only from it",
            )
        dm = src.damping_measurement(nav, model, ctx)
        unchanged("damping_measurement()")
        if dm is not None:
            _check_measurement(who, "damping_measurement()", dm, n, m=2)
    if src.gnss and epochs is not None and len(epochs):
        fix = src.fix(min(k, len(epochs) - 1))
        if fix is not None:
            if not isinstance(fix, Fix):
                _fail(who, f"fix() returned a {type(fix).__name__}, expected fusionkit.plugin.Fix or None")
            pos = np.array([fix.lat_rad, fix.lon_rad, fix.h_m], dtype=np.float64)
            if not np.all(np.isfinite(pos)) or abs(fix.lat_rad) > math.pi / 2:
                _fail(who, f"fix() position {pos} is not finite radians and metres")
            var = _as_array(who, "fix().pos_var_m2", np.asarray(fix.pos_var_m2, dtype=np.float64), (3,))
            if np.any(var <= 0):
                _fail(who, f"fix().pos_var_m2 = {var}, expected variances > 0 [m^2]")
            _as_array(who, "fix().lever_arm_b_m", np.asarray(fix.lever_arm_b_m, dtype=np.float64), (3,))
            if np.shape(fix.vel_n_mps) != (3,):
                _fail(who, f"fix().vel_n_mps has shape {np.shape(fix.vel_n_mps)}, expected (3,) (NaN = none)")
    meas = src.measure(k, nav, model, ctx)
    unchanged("measure()")
    if meas is None:
        return None
    _check_measurement(who, "measure()", meas, n)
    return meas


def _check_measurement(who: str, what: str, meas: Any, n: int, m: int | None = None) -> None:
    if not isinstance(meas, Measurement):
        _fail(
            who,
            f"{what} returned a {type(meas).__name__}, expected fusionkit.plugin.Measurement or None",
        )
    z = np.asarray(meas.z) if not isinstance(meas.z, np.ndarray) else meas.z
    if z.ndim != 1 or z.shape[0] < 1 or (m is not None and z.shape[0] != m):
        _fail(who, f"{what}: z has shape {z.shape}, expected ({m if m is not None else 'm'},) with m >= 1")
    m = z.shape[0]
    _as_array(who, "z", meas.z, (m,))
    if isinstance(meas.H, np.ndarray) and meas.H.shape != (m, n):
        _fail(who, f"H has shape {meas.H.shape}, expected ({m}, {n}) = (len(z), model.n_states)")
    H = _as_array(who, "H", meas.H, (m, n))
    if isinstance(meas.R, np.ndarray) and meas.R.shape != (m, m):
        _fail(who, f"R has shape {meas.R.shape}, expected ({m}, {m}) = (len(z), len(z))")
    R = _as_array(who, "R", meas.R, (m, m))
    _check_psd(who, "R", R)
    if not np.any(H):
        _fail(who, "H is all zeros: the measurement observes no state")
    if not isinstance(meas.source, str) or not meas.source:
        _fail(who, f"source {meas.source!r}, expected the source's name")
    if not (isinstance(meas.t, (float, int, np.floating)) and math.isfinite(float(meas.t))):
        _fail(who, f"t {meas.t!r}, expected a finite time [s]")


# --- error models ------------------------------------------------------------------------------------
def check_error_model(
    model: ErrorModel,
    nav: np.ndarray,
    f_n: np.ndarray,
    noise: ImuNoise,
    dt: float,
    name: str | None = None,
    rng: np.random.Generator | None = None,
) -> None:
    """Check an error model's matrices and feedback at one linearisation point.

    Checks: ``n_states`` a positive int; ``state_names`` n unique strings that
    :meth:`~fusionkit.plugin.ErrorModel.index` finds; ``system()`` Phi, Qd (n, n) finite,
    Qd symmetric PSD, Phi non-singular; ``control_matrix`` L (n, 4); ``control_gain`` K_u
    (4, n), zero for zero gains; ``initial_covariance`` (n, n) symmetric PSD;
    ``correct(nav, 0)`` gives back ``nav``; ``correct(nav, x)`` a finite (10,) with a unit
    quaternion and leaves ``nav`` alone; ``sensor_errors`` two (3,);
    ``reset_sensor_states`` x (n,), P (n, n).
    """
    who = _label("error model", model, name)
    rng = rng if rng is not None else np.random.default_rng(12345)
    n_attr = getattr(model, "n_states", None)
    if not isinstance(n_attr, (int, np.integer)) or isinstance(n_attr, bool) or n_attr <= 0:
        _fail(who, f"n_states is {n_attr!r}, expected a positive int")
    n = int(n_attr)  # type: ignore[arg-type]
    names = tuple(getattr(model, "state_names", ()))
    if len(names) != n:
        _fail(who, f"state_names has {len(names)} names, expected n_states = {n}")
    if not all(isinstance(s, str) and s for s in names):
        _fail(who, "state_names must be non-empty strings")
    if len(set(names)) != n:
        dup = sorted({s for s in names if names.count(s) > 1})
        _fail(who, f"state_names repeat {dup}")
    for i, s in enumerate(names):
        if model.index(s) != i:
            _fail(who, f"index({s!r}) = {model.index(s)}, expected {i}")
    nav = np.asarray(nav, dtype=np.float64)
    nav_before = nav.copy()
    out = model.system(nav, np.asarray(f_n, dtype=np.float64), noise, float(dt))
    if not (isinstance(out, tuple) and len(out) == 2):
        _fail(who, "system() must return (Phi, Qd)")
    Phi = _as_array(who, "Phi", out[0], (n, n))
    Qd = _as_array(who, "Qd", out[1], (n, n))
    _check_psd(who, "Qd", Qd)
    if np.linalg.cond(Phi) > 1e12:
        _fail(
            who,
            f"Phi is singular (condition number {np.linalg.cond(Phi):.3g}); "
            "a transition matrix is invertible",
        )
    L = _as_array(who, "control_matrix()", model.control_matrix(nav), (n, 4))
    del L
    K = _as_array(who, "control_gain(0.02, 1e-5)", model.control_gain(0.02, 1e-5), (4, n))
    del K
    K0 = _as_array(who, "control_gain(0, 0)", model.control_gain(0.0, 0.0), (4, n))
    if np.any(K0):
        _fail(who, "control_gain(0, 0) is not zero: zero gains must mean no damping")
    P0 = model.initial_covariance(noise, np.full(3, 3.0), np.full(3, 0.1), np.radians([0.2, 0.2, 3.0]), nav)
    P0 = _as_array(who, "initial_covariance()", P0, (n, n))
    _check_psd(who, "P0", P0)
    back = _as_array(who, "correct(nav, zeros(n))", np.asarray(model.correct(nav, np.zeros(n))), (10,))
    if not np.allclose(back[:3], nav[:3], rtol=0, atol=1e-9) or not np.allclose(
        back[3:6], nav[3:6], atol=1e-9
    ):
        _fail(
            who,
            "correct(nav, zeros(n)) changed the position or velocity: a zero correction must do nothing",
        )
    if abs(abs(float(np.dot(back[6:10], nav[6:10] / np.linalg.norm(nav[6:10])))) - 1.0) > 1e-9:
        _fail(who, "correct(nav, zeros(n)) changed the attitude: a zero correction must do nothing")
    sig = np.sqrt(np.clip(np.diag(P0), 0.0, None))
    x = rng.standard_normal(n) * np.where(sig > 0, sig, 1e-6)
    corrected = model.correct(nav, x)
    corrected = _as_array(who, "correct(nav, x)", np.asarray(corrected), (10,))
    if abs(float(np.linalg.norm(corrected[6:10])) - 1.0) > 1e-9:
        _fail(
            who,
            f"correct(nav, x) returned a quaternion of norm {np.linalg.norm(corrected[6:10]):.12f}, "
            "expected a unit quaternion",
        )
    if not np.array_equal(nav, nav_before):
        _fail(who, "modified nav in place; return a new array")
    errs = model.sensor_errors(nav, x)
    if not (isinstance(errs, tuple) and len(errs) == 2):
        _fail(who, "sensor_errors() must return (gyro_err_b, acc_err_b)")
    _as_array(who, "sensor_errors()[0] (gyro)", np.asarray(errs[0], dtype=np.float64), (3,))
    _as_array(who, "sensor_errors()[1] (acc)", np.asarray(errs[1], dtype=np.float64), (3,))
    x2, P2 = model.reset_sensor_states(x, P0)
    _as_array(who, "reset_sensor_states() x", np.asarray(x2, dtype=np.float64), (n,))
    P2 = _as_array(who, "reset_sensor_states() P", np.asarray(P2, dtype=np.float64), (n, n))
    _check_psd(who, "reset_sensor_states() P", P2)
    missing = [s for s in NAV_STATE_NAMES if s not in names]
    if missing:
        _fail(who, f"state_names lack {missing}: the navigator and the aiding sources find these by name")
    _check_kernels(who, model, nav, np.asarray(f_n, dtype=np.float64), noise, float(dt), x, P0)


def _check_kernels(
    who: str, model: ErrorModel, nav: np.ndarray, f_n: np.ndarray, noise: ImuNoise, dt: float,
    x: np.ndarray, P0: np.ndarray,
) -> None:  # fmt: skip
    """``kernels(noise)`` gives what the methods give (the navigator calls only the kernels)."""
    k = model.kernels(noise)
    if not isinstance(k, ErrorModelKernels):
        _fail(who, f"kernels() returned a {type(k).__name__}, expected fusionkit.plugin.ErrorModelKernels")
    n = int(model.n_states)
    nav = np.ascontiguousarray(nav, dtype=np.float64)
    Phi, Qd = model.system(nav, f_n, noise, dt)
    Phi_k, Qd_k = k.system(nav, np.ascontiguousarray(f_n), dt)
    if not (np.allclose(Phi_k, Phi, rtol=1e-9, atol=1e-12) and np.allclose(Qd_k, Qd, rtol=1e-9, atol=1e-18)):
        _fail(who, "kernels().system differs from system(): the navigator would run another model")
    x = np.ascontiguousarray(x, dtype=np.float64)
    if not np.allclose(k.correct(nav, x.copy()), model.correct(nav, x), rtol=0, atol=1e-12):
        _fail(who, "kernels().correct differs from correct()")
    ge, ae = k.sensor_errors(nav, x)
    gm, am = model.sensor_errors(nav, x)
    if not (np.allclose(ge, gm, rtol=0, atol=1e-15) and np.allclose(ae, am, rtol=0, atol=1e-15)):
        _fail(who, "kernels().sensor_errors differs from sensor_errors()")
    # reset feedback: what the methods say, step by step
    nav_idx = [model.index(s) for s in NAV_STATE_NAMES]
    want_nav = model.correct(nav, x)
    x_ref = x.copy()
    x_ref[nav_idx] = 0.0
    gb, ab = model.sensor_errors(want_nav, x_ref)
    want_x, want_P = model.reset_sensor_states(x_ref, P0)
    gcal, acal = np.zeros(3), np.zeros(3)
    got_nav, got_x, got_P = k.feedback(nav.copy(), x.copy(), np.array(P0, dtype=np.float64), gcal, acal)
    if not np.allclose(got_nav, want_nav, rtol=0, atol=1e-12):
        _fail(who, "kernels().feedback corrects nav differently from correct()")
    same_x = np.allclose(got_x, want_x, rtol=0, atol=1e-15)
    if not (same_x and np.allclose(got_P, want_P, rtol=1e-12, atol=0)):
        _fail(who, "kernels().feedback leaves x or P differently from reset_sensor_states()")
    if not (np.allclose(gcal, gb, rtol=0, atol=1e-15) and np.allclose(acal, ab, rtol=0, atol=1e-15)):
        _fail(who, "kernels().feedback does not add the sensor-error estimate to the calibration")
    gcal, acal = np.zeros(3), np.zeros(3)
    mx, mP = k.move_sensor_errors(nav, x.copy(), np.array(P0, dtype=np.float64), gcal, acal)
    gb, ab = model.sensor_errors(nav, x)
    want_x, want_P = model.reset_sensor_states(x, P0) if (gb.any() or ab.any()) else (x, P0)
    mx = _as_array(who, "kernels().move_sensor_errors() x", np.asarray(mx, dtype=np.float64), (n,))
    mP = _as_array(who, "kernels().move_sensor_errors() P", np.asarray(mP, dtype=np.float64), (n, n))
    if not (np.allclose(mx, want_x, rtol=0, atol=1e-15) and np.allclose(mP, want_P, rtol=1e-12, atol=0)):
        _fail(who, "kernels().move_sensor_errors leaves x or P differently from reset_sensor_states()")
    if not (np.allclose(gcal, gb, rtol=0, atol=1e-15) and np.allclose(acal, ab, rtol=0, atol=1e-15)):
        _fail(who, "kernels().move_sensor_errors does not add the sensor-error estimate to the calibration")


# --- damping policies ---------------------------------------------------------------------------------
def check_damping_policy(
    policy: DampingPolicy, infos: Sequence[EpochInfo] | None = None, name: str | None = None
) -> list[tuple[float, float]]:
    """Run ``policy.gains`` over ``infos`` (default :func:`epoch_infos`), twice with a
    ``reset()`` between: every gain a finite non-negative float pair, and the same
    sequence after the reset (hysteresis state must be forgotten).

    Returns
    -------
    The gains ``[(k1 [1/s], k2 [1/m]), ...]`` of the first pass.
    """
    who = _label("damping policy", policy, name)
    if not isinstance(policy, DampingPolicy):
        _fail(who, "is not a fusionkit.plugin.DampingPolicy")
    infos = list(infos) if infos is not None else epoch_infos()
    if not infos:
        _fail(who, "no EpochInfo given to check against")

    def run() -> list[tuple[float, float]]:
        policy.reset()
        gains = []
        for info in infos:
            g = policy.gains(copy.copy(info))
            if not (isinstance(g, tuple) and len(g) == 2):
                _fail(
                    who,
                    f"gains() returned {g!r} at t={info.t} ({info.mode}), expected a (k1, k2) tuple",
                )
            try:
                k1, k2 = float(g[0]), float(g[1])
            except (TypeError, ValueError):
                _fail(who, f"gains() returned {g!r} at t={info.t}, expected numbers")
            if not (math.isfinite(k1) and math.isfinite(k2)):
                _fail(who, f"gains() returned non-finite ({k1}, {k2}) at t={info.t} ({info.mode})")
            if k1 < 0 or k2 < 0:
                _fail(
                    who,
                    f"gains() returned negative ({k1}, {k2}) at t={info.t} ({info.mode}); "
                    "the stable sign is in the error model's K_u, gains are magnitudes",
                )
            gains.append((k1, k2))
        return gains

    first = run()
    second = run()
    if first != second:
        i = next(i for i, (a, b) in enumerate(zip(first, second)) if a != b)
        _fail(
            who,
            f"after reset() the gains differ at epoch {i} (t={infos[i].t}): {first[i]} then {second[i]}; "
            "reset() must forget all state",
        )
    return first


# --- smoothers -----------------------------------------------------------------------------------------
class MemoryHistory(FilterHistory):
    """A :class:`~fusionkit.plugin.FilterHistory` held in memory (tests; the engine's is on disk).

    Parameters
    ----------
    epochs : one :class:`~fusionkit.plugin.FilterEpochs` holding every epoch
    state_names : names of the states (default ``s0 s1 ...``)
    """

    def __init__(self, epochs: FilterEpochs, state_names: tuple[str, ...] | None = None):
        self.all = epochs
        self.n_epochs = len(epochs)
        self.n_states = int(epochs.x_post.shape[1])
        self.state_names = state_names or tuple(f"s{i}" for i in range(self.n_states))
        self.reads = 0

    def blocks(self, reverse: bool = False, size: int = 4096) -> Iterator[FilterEpochs]:
        starts = list(range(0, self.n_epochs, size))
        for a in reversed(starts) if reverse else starts:
            b = min(a + size, self.n_epochs)
            self.reads += 1
            e = self.all
            yield FilterEpochs(
                *(np.array(getattr(e, f.name)[a:b]) for f in dataclasses.fields(FilterEpochs))
            )


def linear_history(
    n: int = 5, epochs: int = 40, seed: int = 0, reset_states: int | None = None, m: int = 2
) -> tuple[MemoryHistory, dict[str, Any]]:
    """A random linear-Gaussian forward pass in the engine's form, for smoother tests.

    ``e_k^- = phi_k e_(k-1) + w_k``; at most epochs a measurement ``z = H e^- + v`` (some epochs have
    none: a gap, or a rejected measurement, which the forward pass simply does not apply); reset
    feedback of the first ``reset_states`` states (default ``n - 1``: the last state is an
    augmented state left in the estimate), and at every fifth epoch a damping loop
    ``e <- A e - G u_noise`` (``A = I - G Hu``). The Kalman filter runs through it all.

    Returns
    -------
    history : the forward pass (:class:`MemoryHistory`)
    model : everything a brute-force solution needs: ``P0``, per epoch ``phi``, ``Q``, ``H``,
        ``R``, ``z`` (``None`` without a measurement), ``shift`` (what the feedback subtracted),
        ``A``, ``G``, ``Ru`` (``None`` without a loop)
    """
    rng = np.random.default_rng(seed)
    r = n - 1 if reset_states is None else reset_states

    def spd(k: int, scale: float) -> np.ndarray:
        M = rng.normal(size=(k, k))
        return scale * (M @ M.T / k + 0.5 * np.eye(k))

    P0 = spd(n, 1.0)
    e_true = rng.multivariate_normal(np.zeros(n), P0)
    x, P = np.zeros(n), P0.copy()
    rec: dict[str, list[Any]] = {f.name: [] for f in dataclasses.fields(FilterEpochs)}
    model: dict[str, Any] = {"P0": P0, "phi": [], "Q": [], "H": [], "R": [], "z": [], "shift": [],
                             "A": [], "G": [], "Ru": []}  # fmt: skip
    for k in range(epochs):
        if k == 0:
            Phi, Q = np.eye(n), np.zeros((n, n))
        else:
            Phi = np.eye(n) + 0.15 * rng.normal(size=(n, n))
            Q = spd(n, 0.05)
            e_true = Phi @ e_true + rng.multivariate_normal(np.zeros(n), Q)
            x, P = Phi @ x, Phi @ P @ Phi.T + Q
        measured = k % 7 != 3 and k % 11 != 5  # gaps, rejections: absent
        if measured:
            H = rng.normal(size=(m, n))
            R = spd(m, 0.3)
            z = H @ e_true + rng.multivariate_normal(np.zeros(m), R)
            S = H @ P @ H.T + R
            K = P @ H.T @ np.linalg.inv(S)
            x = x + K @ (z - H @ x)
            IKH = np.eye(n) - K @ H
            P = IKH @ P @ IKH.T + K @ R @ K.T
        x_post, P_post = x.copy(), P.copy()
        shift = np.zeros(n)
        shift[:r] = x[:r]  # the feedback moves the estimate into the nominal
        e_true = e_true - shift
        x = x - shift
        A: np.ndarray | None = None
        G: np.ndarray | None = None
        Ru: np.ndarray | None = None
        if k % 5 == 4:
            G = 0.2 * rng.normal(size=(n, 2))
            Hu = rng.normal(size=(2, n))
            Ru = spd(2, 0.2)
            A = np.eye(n) - G @ Hu
            e_true = A @ e_true - G @ rng.multivariate_normal(np.zeros(2), Ru)
            x, P = A @ x, A @ P @ A.T + G @ Ru @ G.T
        for name, val in (
            ("index", k), ("t", float(k)), ("linked", k > 0), ("phi", Phi), ("qd", Q),
            ("x_post", x_post), ("P_post", P_post), ("loop", np.eye(n) if A is None else A),
            ("x_final", x.copy()), ("P_final", P.copy()),
        ):  # fmt: skip
            rec[name].append(val)
        extra: tuple[tuple[str, Any], ...] = (
            ("phi", Phi), ("Q", Q), ("H", H if measured else None), ("R", R if measured else None),
            ("z", z if measured else None), ("shift", shift), ("A", A), ("G", G), ("Ru", Ru),
        )  # fmt: skip
        for name, val in extra:
            model[name].append(val)
    arrays = {name: np.array(v) for name, v in rec.items()}
    return MemoryHistory(FilterEpochs(**arrays)), model


def check_smoother(smoother: Smoother, name: str | None = None) -> list[SmoothedEpochs]:
    """Run ``smoother`` on :func:`linear_history` (read in blocks of 7 epochs) and check the contract:
    every epoch yielded exactly once with the shapes of :class:`~fusionkit.plugin.SmoothedEpochs`,
    finite, symmetric positive-semidefinite covariances, the last epoch equal to the filter's
    (nothing comes after it), and no smoothed variance above the filtered one.

    Returns
    -------
    The blocks it yielded.
    """
    who = _label("smoother", smoother, name)
    if not isinstance(smoother, Smoother):
        _fail(who, "is not a fusionkit.plugin.Smoother")
    history, _ = linear_history(n=5, epochs=40, seed=3)

    class Small(MemoryHistory):
        def blocks(self, reverse: bool = False, size: int = 4096) -> Iterator[FilterEpochs]:
            return MemoryHistory.blocks(self, reverse, 7)

    hist = Small(history.all)
    out = list(smoother.smooth(hist))
    seen = np.zeros(hist.n_epochs, int)
    n = hist.n_states
    f = hist.all
    for blk in out:
        if not isinstance(blk, SmoothedEpochs):
            _fail(who, f"smooth() yielded a {type(blk).__name__}, expected fusionkit.plugin.SmoothedEpochs")
        k = len(blk.index)
        for what, a, shape in (("x_pre", blk.x_pre, (k, n)), ("x_final", blk.x_final, (k, n)),
                               ("P_final", blk.P_final, (k, n, n))):  # fmt: skip
            a = np.asarray(a)
            if a.shape != shape:
                _fail(who, f"{what} has shape {a.shape}, expected {shape}")
            if not np.isfinite(a).all():
                _fail(who, f"{what} is not finite")
        for i, j in enumerate(np.asarray(blk.index)):
            seen[j] += 1
            Pf = np.asarray(blk.P_final[i])
            _check_psd(f"{who} at epoch {j}", "P_final", Pf)
            if np.any(np.diag(Pf) > np.diag(f.P_final[j]) * (1 + 1e-9) + 1e-12):
                _fail(who, f"smoothed variance above the filtered one at epoch {j}")
            if j == hist.n_epochs - 1 and not (
                np.allclose(blk.x_final[i], f.x_final[j], atol=1e-9)
                and np.allclose(blk.x_pre[i], f.x_post[j], atol=1e-9)
            ):
                _fail(who, "at the last epoch the smoothed estimate must equal the filtered one")
    if np.any(seen != 1):
        j = int(np.flatnonzero(seen != 1)[0])
        _fail(who, f"epoch {j} was yielded {seen[j]} times, expected once")
    return out


# --- readers ------------------------------------------------------------------------------------------
def check_reader(
    reader: Reader, path: Path | str, stream: str, name: str | None = None, block_rows: int = 7
) -> StreamData:
    """Read ``path`` as ``stream`` and check the result.

    Checks: ``stream`` in ``reader.streams``; a :class:`~fusionkit.plugin.StreamData` of
    that stream; ``t`` (N,) finite, strictly increasing; every canonical column of the
    stream present with leading axis N and float dtype; latitudes within +-pi/2 (radians,
    not degrees); ``counts`` ints; and ``iter_blocks(path, stream, block_rows)`` yields
    consecutive blocks that add up to ``read()`` (each at most ``block_rows`` rows when
    the reader overrides ``iter_blocks``).

    Returns
    -------
    The data read.
    """
    who = _label("reader", reader, name)
    if not isinstance(reader, Reader):
        _fail(who, "is not a fusionkit.plugin.Reader")
    if stream not in reader.streams:
        _fail(who, f"does not carry stream {stream!r} (streams = {reader.streams})")
    path = Path(path)
    data = reader.read(path, stream)
    _check_stream(who, data, stream, "read()")
    blocks = list(reader.iter_blocks(path, stream, block_rows))
    if not blocks:
        _fail(who, "iter_blocks() yielded nothing")
    overrides = type(reader).iter_blocks is not Reader.iter_blocks
    for i, b in enumerate(blocks):
        _check_stream(who, b, stream, f"iter_blocks() block {i}")
        if overrides and len(b) > block_rows:
            _fail(
                who,
                f"iter_blocks() block {i} has {len(b)} rows, expected at most block_rows = {block_rows}",
            )
    t_all = np.concatenate([b.t for b in blocks])
    if t_all.shape != data.t.shape or not np.array_equal(t_all, data.t):
        _fail(who, "iter_blocks() blocks do not add up to read(): times differ")
    for col, values in data.columns.items():
        joined = np.concatenate([b.columns[col] for b in blocks])
        if not np.array_equal(joined, values, equal_nan=True):
            _fail(who, f"iter_blocks() blocks do not add up to read(): column {col!r} differs")
    return data


def _check_stream(who: str, data: Any, stream: str, what: str) -> None:
    if not isinstance(data, StreamData):
        _fail(who, f"{what} returned a {type(data).__name__}, expected fusionkit.plugin.StreamData")
    if data.stream != stream:
        _fail(who, f"{what} returned stream {data.stream!r}, expected {stream!r}")
    t = data.t
    if not isinstance(t, np.ndarray) or t.ndim != 1:
        _fail(who, f"{what}: t must be a 1-D numpy array")
    if not np.issubdtype(t.dtype, np.floating):
        _fail(who, f"{what}: t has dtype {t.dtype}, expected float64 seconds")
    if not np.all(np.isfinite(t)):
        _fail(who, f"{what}: t has non-finite times")
    if np.any(np.diff(t) <= 0):
        i = int(np.nonzero(np.diff(t) <= 0)[0][0])
        _fail(who, f"{what}: t is not strictly increasing (t[{i}] = {t[i]}, t[{i + 1}] = {t[i + 1]})")
    n = t.shape[0]
    required = STREAM_COLUMNS.get(stream, {})
    for col, tail in {**required, **OPTIONAL_COLUMNS.get(stream, {})}.items():
        if col not in data.columns:
            if col in required:
                _fail(who, f"{what}: column {col!r} missing; {stream} needs {sorted(required)}")
            continue
        v = data.columns[col]
        if not isinstance(v, np.ndarray) or v.shape != (n, *tail):
            shape = getattr(v, "shape", None)
            _fail(who, f"{what}: column {col!r} has shape {shape}, expected {(n, *tail)}")
        if not np.issubdtype(v.dtype, np.floating):
            _fail(who, f"{what}: column {col!r} has dtype {v.dtype}, expected float64 (NaN = missing)")
    for col, v in data.columns.items():
        if isinstance(v, np.ndarray) and v.shape[:1] != (n,):
            _fail(who, f"{what}: column {col!r} has {v.shape[:1]} rows, expected {n} (one per t)")
    for col in ("lat_rad",):
        if col in data.columns:
            lat = data.columns[col]
            if np.any(np.abs(lat[np.isfinite(lat)]) > math.pi / 2):
                _fail(who, f"{what}: {col} outside +-pi/2: degrees not converted to radians?")
    if not all(isinstance(v, (int, np.integer)) for v in data.counts.values()):
        _fail(who, f"{what}: counts must be ints ({data.counts})")


# --- pytest fixtures ------------------------------------------------------------------------------------
try:  # the fixtures exist only where pytest does; the checks above never need it
    import pytest
except ImportError:  # pragma: no cover - plugin authors may use the checks without pytest
    pytest = None  # type: ignore[assignment]

if pytest is not None:

    @pytest.fixture
    def fk_registry(monkeypatch: Any) -> Iterator[Callable[..., Any]]:
        """Factory: ``fk_registry(plugins=None, disable=(), install=False)`` -> Registry.

        ``plugins`` registers exactly those plugin objects (modules, instances or
        ``(name, obj)`` pairs); None loads the installed entry points. ``install=True``
        also makes that plugin set the one ``load_config`` and the CLI see, for this test.
        The registry cache is cleared before and after.
        """
        from fusionkit import manager

        manager._cached_registry.cache_clear()

        def factory(
            plugins: Sequence[Any] | None = None, disable: Iterable[str] = (), install: bool = False
        ) -> Any:
            registry = make_registry(plugins, disable)
            if install:
                if plugins is None:
                    raise ValueError("install=True needs plugins=[...] (entry points are installed already)")
                install_plugins(plugins, monkeypatch.setattr)
            return registry

        yield factory
        manager._cached_registry.cache_clear()

    @pytest.fixture
    def fk_nav_state() -> np.ndarray:
        """A navigation state (10,): 45 N 15 E, 120 m, 10 m/s north-east, slightly tilted."""
        return nav_state()

    @pytest.fixture
    def fk_noise() -> ImuNoise:
        """The :class:`~fusionkit.plugin.ImuNoise` of a consumer MEMS IMU."""
        return imu_noise()

    @pytest.fixture
    def fk_build_context(tmp_path: Path) -> BuildContext:
        """A :class:`~fusionkit.plugin.BuildContext` with the default sensors, base_dir = tmp_path."""
        return build_context(base_dir=tmp_path)

    @pytest.fixture
    def fk_epoch_infos() -> list[EpochInfo]:
        """A sweep of :class:`~fusionkit.plugin.EpochInfo` over FINE, NAV, PRED and manoeuvre levels."""
        return epoch_infos()

    @pytest.fixture
    def fk_error_model() -> ErrorModel:
        """The core's 15-state error model (:class:`fusionkit.nav.errormodel.Stancic15`), for aiding tests."""
        from fusionkit.nav.errormodel import Stancic15

        return Stancic15()
