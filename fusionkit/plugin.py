"""The public API for plugin authors: everything a plugin imports comes from here.

A plugin is a module (or object) with hook implementations, registered through
the ``fusionkit`` entry-point group::

    # pyproject.toml of your distribution
    [project.entry-points.fusionkit]
    mybaro = "fusionkit_baro.plugin"

    # fusionkit_baro/plugin.py
    from fusionkit.plugin import AidingSource, ComponentSpec, Params, hookimpl

    class BaroParams(Params):
        name: Literal["baro"] = "baro"   # not needed: the registry adds the tag
        height_std_m: float = 0.5

    @hookimpl
    def fusionkit_register_components():
        return [ComponentSpec("aiding", "baro", BaroParams, make_baro, "barometric height")]

Component interfaces work on blocks of samples (arrays); the navigator never
makes one Python call per IMU sample. Shapes, units and frames follow the
conventions in :mod:`fusionkit` (SI, NED, FRD, scalar-first quaternions, the
10-element navigation state ``[lat, lon, h, vn, ve, vd, qw, qx, qy, qz]``).

Slots
-----
``reader``        turns a file into a :class:`StreamData` (``inputs.<stream>.format``).
``imu_model``     an IMU's error model: describes its noise to the filter
                  (:class:`ImuNoise`), corrupts truth in simulation, compensates
                  known deterministic errors.
``mechanization`` the strapdown INS: propagates the navigation state over a block.
``error_model``   the linear error-state model of the EKF (F, Q, L, corrections).
``aiding``        a measurement source: GPS, odometer, magnetometer, ZUPT, ...:
                  ``(z, H, R)`` or nothing at each of its epochs.
``damping``       the control-signal policy of eqs. 7-8, 10: ``(k1, k2)`` per epoch.
``alignment``     initial alignment: coarse levelling/azimuth and the fine-stage plan.
``smoother``      post-processing over the whole run: smoothed error states from the forward
                  pass's epoch history (:class:`FilterHistory`), e.g. fixed-interval RTS.
"""

from __future__ import annotations

import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import pluggy
from pydantic import BaseModel, ConfigDict

if TYPE_CHECKING:  # the sensors section's model lives above this module (fusionkit.nav.sensors)
    from fusionkit.nav.sensors import SensorsSpec

__all__ = [
    "SLOTS",
    "STREAMS",
    "MODES",
    "NAV_STATE_NAMES",
    "hookimpl",
    "Params",
    "ComponentSpec",
    "BuildContext",
    "StreamData",
    "ImuNoise",
    "Measurement",
    "EpochInfo",
    "EpochContext",
    "Fix",
    "AlignmentResult",
    "ErrorModelKernels",
    "Reader",
    "ImuModel",
    "Mechanization",
    "ErrorModel",
    "AidingSource",
    "DampingPolicy",
    "Alignment",
    "FilterEpochs",
    "FilterHistory",
    "SmoothedEpochs",
    "Smoother",
    "njit",
    "kernels",
]

from fusionkit import kernels  # noqa: E402 - the public compiled kernels (fusionkit.kernels)
from fusionkit._jit import njit  # noqa: E402 - optional compiled kernels for plugins (lazy numba)

#: Marker for hook implementations in plugins (``@hookimpl``).
hookimpl = pluggy.HookimplMarker("fusionkit")

#: The component slots, in pipeline order.
SLOTS: tuple[str, ...] = (
    "reader",
    "imu_model",
    "mechanization",
    "error_model",
    "aiding",
    "damping",
    "alignment",
    "smoother",
)

#: The input streams fusionkit knows. A plugin adds another by registering a reader whose
#: :attr:`Reader.streams` names it (and an aiding source whose :attr:`AidingSource.stream`
#: consumes it); ``inputs.<stream>`` then accepts it. ``reference`` (truth, for scoring) is
#: never handed to a plugin.
STREAMS: tuple[str, ...] = ("imu", "gps", "odometer", "magnetometer", "reference")

#: The navigator's regimes (Fig. 2), in order; ``trajectory.csv``'s ``mode`` column.
MODES: tuple[str, ...] = ("INIT", "COARSE", "FINE", "NAV", "PRED")

#: Error states every error model must name (:attr:`ErrorModel.state_names`): velocity, tilt and
#: position errors in NED, ``delta = computed - true``. The navigator and the aiding sources find
#: them by name, so their order and any further (sensor, augmented) states are the model's choice.
NAV_STATE_NAMES: tuple[str, ...] = ("dVn", "dVe", "dVd", "phiN", "phiE", "phiD", "dlat", "dlon", "dh")


class Params(BaseModel):
    """Base of every plugin's params model: unknown keys are errors, values frozen.

    Name fields with their units (``pos_std_m``, ``gyro_bias_deg_per_h``). The
    registry adds the discriminating ``name`` tag itself; do not declare it.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)


@dataclass(frozen=True)
class ComponentSpec:
    """What a plugin registers: one component class for one slot.

    Parameters
    ----------
    slot : str
        One of :data:`SLOTS`.
    name : str
        The name a config uses (``pipeline.damping.name``); unique per slot.
    params : type[Params]
        Its params model (defaults for every field a user may leave out).
    factory : callable
        ``factory(params, ctx: BuildContext) -> component`` building an instance of
        the slot's interface.
    summary : str
        One line for ``fusionkit plugins``.
    """

    slot: str
    name: str
    params: type[Params]
    factory: Callable[[Any, BuildContext], Any]
    summary: str


@dataclass(frozen=True)
class BuildContext:
    """What a factory may use besides its params: the run's facts that concern its component.

    Built by the engine for each component; a component of the ``aiding``, ``imu_model``
    or ``mechanization`` slot gets the facts of the input stream it consumes, the ``alignment``
    those of the ``gps`` stream (its lever arm).

    Attributes
    ----------
    sensors : fusionkit.nav.sensors.SensorsSpec
        The validated ``sensors`` config section, the one home of sensor noise figures
        (``ctx.sensors.gps.si().pos_std_m``, ...).
    base_dir : Path
        Directory of the config file (relative paths resolve against it).
    seed : int
        The run's seed (simulation, Monte Carlo).
    stream : str
        The input stream the component consumes (``AidingSource.stream``), or ``""``.
    lever_arm_m : tuple of 3 floats
        ``inputs.<stream>.lever_arm_m``: that sensor's position relative to the IMU, FRD [m].
    declination_deg : float
        Magnetic declination for the magnetometer stream (``inputs.magnetometer.declination_deg``,
        or the simulated sensor's) [deg]; 0 elsewhere.
    min_sats : int
        ``filter.min_sats``: a GNSS fix with fewer satellites is not used.
    max_pdop : float
        ``filter.max_pdop``: a GNSS fix with a larger PDOP is not used.

    A plugin never sees the outage schedule or the reference: withheld epochs simply do not
    reach it, as in a real system.
    """

    sensors: SensorsSpec | None = None
    base_dir: Path = field(default_factory=Path.cwd)
    seed: int = 0
    stream: str = ""
    lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    declination_deg: float = 0.0
    min_sats: int = 4
    max_pdop: float = 1e9

    @property
    def options(self) -> dict[str, Any]:
        """Deprecated (fusionkit 0.1's free-form dict): use the typed attributes."""
        warnings.warn(
            "BuildContext.options is deprecated: use ctx.lever_arm_m, ctx.min_sats, ctx.max_pdop, "
            "ctx.declination_deg",
            DeprecationWarning,
            stacklevel=2,
        )
        return {
            "lever_arm_m": self.lever_arm_m,
            "min_sats": self.min_sats,
            "max_pdop": self.max_pdop,
            "declination_deg": self.declination_deg,
        }


@dataclass
class StreamData:
    """A block of one input stream, in SI units and fusionkit frames.

    Attributes
    ----------
    stream : str
        ``imu``, ``gps``, ``odometer``, ``magnetometer`` or ``reference``.
    t : ndarray, shape (N,)
        Time [s], strictly increasing, on the input files' time scale.
    columns : dict of str to ndarray
        Canonical columns by stream (leading axis N; NaN = value missing):

        - imu: ``gyro_radps`` (N, 3), ``acc_mps2`` (N, 3): rates in the IMU/body
          frame, averages over the interval ending at ``t``.
        - gps: ``lat_rad``, ``lon_rad``, ``h_m`` (N,), ``vel_n_mps`` (N, 3),
          ``sats`` (N,), ``pdop`` (N,), ``pos_std_m`` (N, 3) NED 1-sigma,
          ``vel_std_mps`` (N, 3), ``quality`` (N,) (RTKLIB Q, 0 = unknown).
        - odometer: ``speed_mps`` (N,), signed along body x.
        - magnetometer: ``mag_uT`` (N, 3), body frame.
        - reference: ``lat_rad``, ``lon_rad``, ``h_m`` (N,), ``vel_n_mps`` (N, 3),
          ``rpy_rad`` (N, 3).
    source : str
        The file it came from (for messages).
    counts : dict of str to int
        Handled data problems (``skipped_lines``, ``gaps``, ...) for the run report.
    meta : dict
        Anything else a reader knows (units found, header, time system).
    """

    stream: str
    t: np.ndarray
    columns: dict[str, np.ndarray]
    source: str = ""
    counts: dict[str, int] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @classmethod
    def concat(cls, blocks: list[StreamData]) -> StreamData:
        """One stream from consecutive blocks of it: rows appended, counts summed, meta merged.

        Stream name and source are the first block's; a single block is returned as it is.
        """
        if not blocks:
            raise ValueError("StreamData.concat: no blocks")
        b0 = blocks[0]
        if len(blocks) == 1:
            return b0
        counts: dict[str, int] = {}
        meta: dict[str, Any] = {}
        for b in blocks:
            for k, v in b.counts.items():
                counts[k] = counts.get(k, 0) + v
            meta.update(b.meta)
        cols = {k: np.concatenate([b.columns[k] for b in blocks]) for k in b0.columns}
        return cls(b0.stream, np.concatenate([b.t for b in blocks]), cols, b0.source, counts, meta)

    def select(self, mask: np.ndarray) -> StreamData:
        """The rows where ``mask`` is true (a boolean array of shape (N,))."""
        return StreamData(
            self.stream,
            self.t[mask],
            {k: v[mask] for k, v in self.columns.items()},
            self.source,
            dict(self.counts),
            dict(self.meta),
        )


@dataclass(frozen=True)
class ImuNoise:
    """An IMU's stochastic error figures, in SI, per body axis (each shape (3,)).

    Attributes
    ----------
    gyro_psd : white angular-rate noise PSD [rad^2/s] (ARW^2).
    acc_psd : white specific-force noise PSD [(m/s^2)^2/s] (VRW^2).
    gyro_bias_std : initial 1-sigma of the gyro bias (turn-on) [rad/s].
    acc_bias_std : initial 1-sigma of the accelerometer bias [m/s^2].
    gyro_gm_beta : inverse correlation time of the Gauss-Markov gyro drift [1/s] (eq. 9 beta).
    gyro_gm_std : steady-state 1-sigma of that drift [rad/s] (eq. 9 A).
    gyro_rw_psd : gyro bias random-walk PSD [(rad/s)^2/s].
    acc_rw_psd : accelerometer bias random-walk PSD [(m/s^2)^2/s].
    """

    gyro_psd: np.ndarray
    acc_psd: np.ndarray
    gyro_bias_std: np.ndarray
    acc_bias_std: np.ndarray
    gyro_gm_beta: np.ndarray
    gyro_gm_std: np.ndarray
    gyro_rw_psd: np.ndarray
    acc_rw_psd: np.ndarray


@dataclass
class Measurement:
    """One measurement of the error state: ``z = H x + v``, ``v ~ N(0, R)``.

    With ``delta = computed - true``, ``z`` is INS-predicted minus measured
    (e.g. ``pos_INS - pos_GPS``).

    Attributes
    ----------
    z : ndarray (m,)
    H : ndarray (m, n)
    R : ndarray (m, m), symmetric positive semi-definite
    source : str   the aiding source's name (logs, report)
    t : float      time of validity [s]
    """

    z: np.ndarray
    H: np.ndarray
    R: np.ndarray
    source: str
    t: float


@dataclass
class EpochInfo:
    """What a damping policy sees at each filter epoch (never per IMU sample).

    Attributes
    ----------
    t : float          epoch time [s]
    mode : str         regime for the block that follows: ``FINE``, ``NAV`` or ``PRED``
    gps_available : bool   a GNSS fix was applied at this epoch
    f_h_mps2 : float   horizontal magnitude of the block's mean specific force in the nav frame
                       [m/s^2] (gravity-free in a level vehicle: the manoeuvre level)
    f_h_max_mps2 : float   the larger of that and the largest per-sample body x-y specific force
                       of the block [m/s^2]
    turn_rate_radps : float   largest |yaw rate| (body z) over the block [rad/s]
    speed_mps : float  horizontal speed from the INS [m/s]
    dt : float         length of the block [s]
    """

    t: float
    mode: str
    gps_available: bool
    f_h_mps2: float
    f_h_max_mps2: float
    turn_rate_radps: float
    speed_mps: float
    dt: float


@dataclass(slots=True)
class EpochContext:
    """What an aiding source sees at a filter epoch besides the INS state (``measure``'s ``ctx``).

    One instance is reused from epoch to epoch: read it, do not keep it or modify its arrays.

    Attributes
    ----------
    t : float               time of the INS state ``nav`` [s]
    mode : str              regime: ``FINE``, ``NAV`` or ``PRED``
    dcm_nb : ndarray (3, 3) body-to-NED DCM of ``nav``
    stationary : bool       the IMU block before the epoch looked like a standstill (the
                            thresholds of the first source with :meth:`AidingSource.standstill_thresholds`)
    omega_ib_b : ndarray (3,)   last angular rate of the block, body frame [rad/s]
    f_b : ndarray (3,)      mean specific force over the block, body frame [m/s^2]
    dt_extrap : float       measurement time minus ``t`` [s]: extrapolate the INS by this much
                            (the fix was valid slightly after or before the state)
    """

    t: float = 0.0
    mode: str = "NAV"
    dcm_nb: np.ndarray = field(default_factory=lambda: np.eye(3))
    stationary: bool = False
    omega_ib_b: np.ndarray = field(default_factory=lambda: np.zeros(3))
    f_b: np.ndarray = field(default_factory=lambda: np.zeros(3))
    dt_extrap: float = 0.0

    def __getitem__(self, key: str) -> Any:
        """Deprecated mapping access of fusionkit 0.1 (``ctx["mode"]``): use ``ctx.mode``."""
        warnings.warn(
            f'EpochContext["{key}"] is deprecated: use ctx.{key}', DeprecationWarning, stacklevel=2
        )
        try:
            return getattr(self, key)
        except AttributeError:
            raise KeyError(key) from None

    def get(self, key: str, default: Any = None) -> Any:
        """Deprecated mapping access of fusionkit 0.1 (``ctx.get("mode")``): use ``ctx.mode``."""
        warnings.warn(
            f"EpochContext.get({key!r}) is deprecated: use ctx.{key}", DeprecationWarning, stacklevel=2
        )
        return getattr(self, key, default)


@dataclass(frozen=True)
class Fix:
    """A GNSS position (and velocity) fix, for initialisation and the heading from the course.

    Attributes
    ----------
    t : float                   time of validity [s]
    lat_rad, lon_rad, h_m : float   antenna position (geodetic, ellipsoidal height)
    vel_n_mps : ndarray (3,)    antenna velocity, NED [m/s] (NaN: not measured)
    pos_var_m2 : ndarray (3,)   variance of the N, E, D position [m^2]
    lever_arm_b_m : ndarray (3,)    antenna position relative to the IMU, body frame [m]
    """

    t: float
    lat_rad: float
    lon_rad: float
    h_m: float
    vel_n_mps: np.ndarray
    pos_var_m2: np.ndarray
    lever_arm_b_m: np.ndarray


@dataclass
class AlignmentResult:
    """The outcome of coarse alignment.

    Attributes
    ----------
    nav : ndarray (10,)      navigation state at ``t``
    t : float                time it refers to [s]
    gyro_bias_b : ndarray (3,)   gyro drift calibrated while stationary [rad/s]
    acc_bias_b : ndarray (3,)    accelerometer bias estimate [m/s^2] (zeros if unobservable)
    att_std_rad : ndarray (3,)   1-sigma of roll, pitch, yaw after coarse alignment
    info : dict              anything for the report (method, heading source, ...)
    heading_pending : bool   the heading is not known yet: the navigator takes it from the
                             course over ground of the first GNSS fix (of a source with
                             :attr:`AidingSource.gnss`) whose horizontal speed reaches
                             ``course_min_speed_mps``; until then, after FINE, the INS
                             follows the fixes (position and velocity reset to each)
    course_min_speed_mps : float   that speed [m/s]
    vel_std_mps : ndarray (3,) or None   1-sigma of the NED velocity in ``nav`` [m/s]
                             (None: ``filter.init_vel_std_mps``)
    pos_std_m : ndarray (3,) or None     1-sigma of the NED position in ``nav`` [m]
                             (None: the GNSS spec's ``pos_std_m``, else ``filter.init_pos_std_m``)
    gyro_bias_std_radps : ndarray (3,) or None   1-sigma of the gyro drift left after
                             ``gyro_bias_b`` [rad/s] (None: the IMU spec's turn-on figures)
    acc_bias_std_mps2 : ndarray (3,) or None     1-sigma of the accelerometer bias left after
                             ``acc_bias_b`` [m/s^2] (None: the IMU spec's)
    """

    nav: np.ndarray
    t: float
    gyro_bias_b: np.ndarray
    acc_bias_b: np.ndarray
    att_std_rad: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)
    heading_pending: bool = False
    course_min_speed_mps: float = 3.0
    vel_std_mps: np.ndarray | None = None
    pos_std_m: np.ndarray | None = None
    gyro_bias_std_radps: np.ndarray | None = None
    acc_bias_std_mps2: np.ndarray | None = None


@dataclass(frozen=True)
class ErrorModelKernels:
    """The per-epoch operations of an error model, as the navigator calls them.

    :meth:`ErrorModel.kernels` returns one for the run's IMU noise. The default is built
    from the model's methods; a model with compiled kernels returns its own (the builtin
    15-state models do, from the public kernels :mod:`fusionkit.kernels`, also
    ``fusionkit.plugin.kernels``). Every array argument is float64 and C-contiguous.

    Attributes
    ----------
    system : ``system(nav, f_n, dt) -> (Phi, Qd)``
        :meth:`ErrorModel.system` with the noise bound.
    correct : ``correct(nav, x) -> nav``
        :meth:`ErrorModel.correct`: a new (10,) with the navigation part of ``x`` fed back.
    sensor_errors : ``sensor_errors(nav, x) -> (gyro_err_b, acc_err_b)``
        :meth:`ErrorModel.sensor_errors`.
    feedback : ``feedback(nav, x, P, gyro_cal, acc_cal) -> (nav, x, P)``
        Reset feedback after an epoch: the navigation part of ``x`` fed back into ``nav`` and
        zeroed, the sensor-error estimate added to the IMU calibration ``gyro_cal``,
        ``acc_cal`` (each (3,), updated in place) and its states reset
        (:meth:`ErrorModel.reset_sensor_states`). May work on ``x`` in place.
    move_sensor_errors : ``move_sensor_errors(nav, x, P, gyro_cal, acc_cal) -> (x, P)``
        The sensor part only (output feedback keeps the navigation part in ``x``).
    """

    system: Callable[[np.ndarray, np.ndarray, float], tuple[np.ndarray, np.ndarray]]
    correct: Callable[[np.ndarray, np.ndarray], np.ndarray]
    sensor_errors: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    feedback: Callable[..., tuple[np.ndarray, np.ndarray, np.ndarray]]
    move_sensor_errors: Callable[..., tuple[np.ndarray, np.ndarray]]


class Reader(ABC):
    """Reads files of one format into :class:`StreamData` (the ``reader`` slot).

    Its params model holds the reader options a config puts beside
    ``inputs.<stream>.path``. Bad input raises :class:`fusionkit.errors.InputError`
    with ``FILE:LINE: what is wrong, what was expected``.
    """

    #: Streams this format can carry.
    streams: ClassVar[tuple[str, ...]] = STREAMS

    @abstractmethod
    def read(self, path: Path, stream: str) -> StreamData:
        """Read a whole (aiding-size) stream."""

    def iter_blocks(self, path: Path, stream: str, block_rows: int = 1 << 16) -> Iterator[StreamData]:
        """Yield consecutive blocks of at most ``block_rows`` rows, in constant memory.

        The default reads the whole file; readers of large IMU files override it.
        """
        yield self.read(path, stream)


class ImuModel(ABC):
    """An IMU's error model (the ``imu_model`` slot)."""

    @abstractmethod
    def noise(self) -> ImuNoise:
        """The stochastic figures the filter builds Q from."""

    def compensate(self, gyro_radps: np.ndarray, acc_mps2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Remove known deterministic errors (calibration) from raw rates, shape (N, 3) each."""
        return gyro_radps, acc_mps2

    def corrupt(
        self, t: np.ndarray, gyro_radps: np.ndarray, acc_mps2: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """Simulation: true rates (N, 3) -> measured rates (N, 3).

        May be called on consecutive blocks of one drive; the instance keeps the
        state (drifts, random walks) that makes the blocks continuous. Optional: fusionkit's
        own simulator corrupts from the ``sensors`` specs and does not call it.
        """
        raise NotImplementedError(f"{type(self).__name__} does not simulate")


class Mechanization(ABC):
    """The strapdown INS (the ``mechanization`` slot), eqs. 1-6."""

    @abstractmethod
    def propagate(
        self,
        nav: np.ndarray,
        dt: np.ndarray,
        dtheta_b: np.ndarray,
        dvel_b: np.ndarray,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Propagate the navigation state over a block of IMU increments.

        Parameters
        ----------
        nav : ndarray (10,)     state at the start of the block
        dt : ndarray (N,)       sample intervals [s]
        dtheta_b : ndarray (N, 3)   angular increments [rad], body frame
        dvel_b : ndarray (N, 3)     velocity increments [m/s], body frame
        out : ndarray (N, 10), optional   filled with the state after each sample

        Returns
        -------
        ndarray (10,)   state at the end of the block
        """

    def reset(self) -> None:  # noqa: B027 - optional hook, default does nothing
        """Forget multi-sample history (coning/sculling, the slow-rate group): called when
        navigation starts, after the alignment."""


class ErrorModel(ABC):
    """The EKF's linear error-state model (the ``error_model`` slot), eq. 9.

    States are ``delta = computed - true``. The control input of eq. 10 is the
    4-vector ``u = [u_N^v, u_E^v, u_N^phi, u_E^phi]`` entering as ``L u``.
    """

    n_states: int
    state_names: tuple[str, ...]

    @abstractmethod
    def system(
        self, nav: np.ndarray, f_n: np.ndarray, noise: ImuNoise, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Discrete transition and process noise over ``dt`` [s].

        Parameters
        ----------
        nav : (10,)  navigation state (linearisation point)
        f_n : (3,)   mean specific force over the interval, nav frame [m/s^2]
        noise : ImuNoise
        dt : float

        Returns
        -------
        Phi : (n, n), Qd : (n, n)
        """

    @abstractmethod
    def control_matrix(self, nav: np.ndarray) -> np.ndarray:
        """``L`` (n, 4) mapping the control vector into the state derivative.

        The navigator evaluates it once per gain pair and run (at the first damped epoch):
        ``L`` must not change with ``nav`` in a way that matters over a run (the 15-state
        models' ``L`` is constant)."""

    @abstractmethod
    def control_gain(self, k1_per_s: float, k2_per_m: float) -> np.ndarray:
        """``K_u`` (4, n) with ``u = -K_u x``: eq. 10 with the stable sign choice."""

    @abstractmethod
    def initial_covariance(
        self, noise: ImuNoise, pos_std_m: np.ndarray, vel_std_mps: np.ndarray, att_std_rad: np.ndarray,
        nav: np.ndarray,
    ) -> np.ndarray:
        """``P0`` (n, n) from the 1-sigma position (NED), velocity and attitude errors."""

    @abstractmethod
    def correct(self, nav: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Feed the navigation part of ``x`` back into ``nav`` (eqs. 13-15); returns a new (10,)."""

    @abstractmethod
    def sensor_errors(self, nav: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Estimated gyro and accelerometer errors in the body frame [rad/s], [m/s^2], each (3,)."""

    @abstractmethod
    def reset_sensor_states(self, x: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """After the sensor errors were moved into the IMU compensation: zero them in ``x``
        and transform ``P`` accordingly."""

    def index(self, name: str) -> int:
        """Position of the state called ``name`` in :attr:`state_names`."""
        return self.state_names.index(name)

    def kernels(self, noise: ImuNoise) -> ErrorModelKernels:
        """The operations the navigator calls at every epoch, for the run's ``noise``.

        Called once per run. The default wraps the methods above; override it to hand the
        navigator compiled kernels (``fusionkit.plugin.kernels``: closures over
        ``fill_system`` and ``discretize_taylor`` for a 15-state model of that layout,
        ``correct_nav``, ``reset_core_states``). Whatever it returns must give
        the same numbers as the methods: :func:`fusionkit.testing.check_error_model` checks it.
        A subclass that overrides one of the methods of a model with its own kernels must
        override this too.
        """
        nav_idx = np.array([self.index(nm) for nm in NAV_STATE_NAMES])

        def system(nav: np.ndarray, f_n: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
            return self.system(nav, f_n, noise, dt)

        def move_sensor_errors(
            nav: np.ndarray, x: np.ndarray, P: np.ndarray, gyro_cal: np.ndarray, acc_cal: np.ndarray
        ) -> tuple[np.ndarray, np.ndarray]:
            gb, ab = self.sensor_errors(nav, x)
            if gb.any() or ab.any():
                gyro_cal += gb
                acc_cal += ab
                x, P = self.reset_sensor_states(x, P)
            return x, P

        def feedback(
            nav: np.ndarray, x: np.ndarray, P: np.ndarray, gyro_cal: np.ndarray, acc_cal: np.ndarray
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            nav = self.correct(nav, x)
            x[nav_idx] = 0.0
            x, P = move_sensor_errors(nav, x, P, gyro_cal, acc_cal)
            return nav, x, P

        return ErrorModelKernels(system, self.correct, self.sensor_errors, feedback, move_sensor_errors)


class AidingSource(ABC):
    """A measurement source (the ``aiding`` slot): GPS, odometer, magnetometer, ZUPT, ...

    The navigator binds the source's stream once, then calls :meth:`measure` at each of
    its epochs (1 Hz for GPS), never per IMU sample. What the navigator does with a source
    follows only from what the source declares here:

    ``stream``
        The input stream it consumes (``inputs.<stream>``), bound with :meth:`bind`; ``""``
        for a pseudo-measurement (ZUPT, NHC), which is asked at every filter epoch.
    ``role``
        ``"update"``: :meth:`measure` gives EKF measurements at :meth:`epochs`.
        ``"damping"``: the source drives the control signal in PREDICTION through
        :meth:`damping_measurement` (the paper's odometer) and is never an EKF update.
    ``gnss``
        The source is a GNSS receiver: its epochs inside an outage window are withheld (never
        measured: they do not reach the source), they count as GNSS epochs in the report,
        they decide NAV (applied) against PRED (absent, withheld, low quality, rejected),
        and :meth:`fix` provides the position for INIT and the course for a pending heading.
    ``active_modes``
        Regimes in which the source measures; epochs outside them cost nothing.

    Attributes
    ----------
    counts : dict of str to int
        What the source handled (``missing``, ``low_quality``, ``applied``): the run report
        shows it under ``aiding.<name>``; every key not in :attr:`tallies` is also reported as
        a warning ``aiding.<name>.<key>`` (report.json ``warnings``).
    tallies : frozenset of str
        Keys of ``counts`` that are tallies of normal work, not handled problems (default
        ``applied`` and ``used``); a source adds its own (``tallies = AidingSource.tallies |
        {"captured"}``).
    """

    #: The input stream it consumes, or ``""`` for pseudo-measurements (ZUPT, NHC).
    stream: ClassVar[str] = ""
    #: ``"update"`` (an EKF measurement) or ``"damping"`` (drives the control signal in PREDICTION).
    role: str = "update"
    #: A GNSS receiver (withheld in outages, decides NAV/PRED, gives fixes for INIT and heading).
    gnss: ClassVar[bool] = False
    #: Regimes in which the source measures (``{"FINE"}``, ...); ``None`` = all. Epochs of an
    #: inactive source are skipped by the navigator and cost nothing.
    active_modes: frozenset[str] | None = None
    #: Keys of :attr:`counts` that are tallies, not problems (never reported as warnings).
    tallies: ClassVar[frozenset[str]] = frozenset({"applied", "used"})

    @property
    def counts(self) -> dict[str, int]:
        """What the source handled, for the run report (a dict the source updates)."""
        return self.__dict__.setdefault("_fk_counts", {})  # type: ignore[no-any-return]

    @counts.setter
    def counts(self, value: dict[str, int]) -> None:
        self.__dict__["_fk_counts"] = value

    def bind(self, data: StreamData | None) -> None:  # noqa: B027 - optional hook
        """Receive the whole stream before the run (vectorise any preparation here).

        For a ``gnss`` source the epochs inside outage windows are already removed.
        """

    def epochs(self) -> np.ndarray | None:
        """Times [s] of the source's measurements, sorted; ``None`` = at every filter epoch."""
        return None

    @abstractmethod
    def measure(self, k: int, nav: np.ndarray, model: ErrorModel, ctx: EpochContext) -> Measurement | None:
        """The measurement at epoch ``k`` given the INS state ``nav`` at ``ctx.t``.

        ``k`` indexes :meth:`epochs` (0 for a pseudo-measurement). Returns ``None`` when
        there is nothing to use (absent, too few satellites, NaN). Error states are found by
        name (``model.index("dVn")``, :data:`NAV_STATE_NAMES`).
        """

    def fix(self, k: int) -> Fix | None:
        """A ``gnss`` source: its fix ``k`` (an index of :meth:`epochs`), or ``None`` if unusable."""
        return None

    def damping_measurement(
        self, nav: np.ndarray, model: ErrorModel, ctx: EpochContext
    ) -> Measurement | None:
        """A ``damping`` source: the measured horizontal velocity error at ``ctx.t``.

        ``z`` (2,) estimates ``[dVn, dVe]`` (INS minus measured velocity, NED [m/s]), ``H``
        (2, n) is how it depends on the error state (including any tilt coupling) and ``R``
        (2, 2) its noise. The navigator feeds it back as the control ``u = -K_d z``
        (``K_d`` the ``dVn``, ``dVe`` columns of the error model's control gain) and
        propagates the covariance of the damped loop with ``H`` and ``R``. Use only data
        stamped at or before ``ctx.t``. ``None``: no signal (no damping this epoch).
        """
        return None

    def standstill_thresholds(self) -> tuple[float, float] | None:
        """``(gyro [rad/s], acc [m/s^2])`` for the navigator's standstill detector
        (:attr:`EpochContext.stationary`), or ``None``. The first source that gives them
        wins; without one the detector uses 0.01 rad/s and 0.05 m/s^2."""
        return None


class DampingPolicy(ABC):
    """The control-signal policy (the ``damping`` slot), eqs. 7-8, 10."""

    @abstractmethod
    def gains(self, info: EpochInfo) -> tuple[float, float]:
        """``(k1 [1/s], k2 [1/m])`` for the coming block; ``(0, 0)`` = no damping."""

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget hysteresis state (a new run)."""


class Alignment(ABC):
    """Initial alignment (the ``alignment`` slot): INIT -> COARSE -> FINE."""

    def bind(self, gps: StreamData | None, mag: StreamData | None) -> None:  # noqa: B027 - optional hook
        """The GNSS and magnetometer streams the alignment may look at, before :meth:`plan`
        (withheld epochs removed; ``None`` when absent). The default ignores them; an
        alignment that plans from the GNSS (a moving start, a choice between methods)
        keeps them. The same streams are passed again to :meth:`coarse`."""

    @abstractmethod
    def plan(self, imu_head: StreamData) -> tuple[float, float]:
        """``(t_coarse_end, t_fine_end)``: the end times [s, on the input time scale] of COARSE
        and FINE, from the first IMU block (fixed durations, or a stationarity detector).
        ``t_fine_end <= t_coarse_end``: no FINE (navigation starts after COARSE)."""

    @abstractmethod
    def coarse(
        self,
        imu: StreamData,
        gps: StreamData | None,
        mag: StreamData | None,
        declination_rad: float,
    ) -> AlignmentResult:
        """Levelling, gyro drift calibration and azimuth from the stationary window ``imu``."""

    def streams_needed(self) -> tuple[str, ...]:
        """The input streams this alignment, with its params, cannot do without (``fusionkit
        validate`` reports a config that does not give them). Default: none."""
        return ()


@dataclass(frozen=True)
class FilterEpochs:
    """A block of consecutive filter epochs of the forward pass, as a smoother reads them.

    Leading axis ``N`` (epochs, in increasing order within the block); ``n`` is the error model's
    :attr:`ErrorModel.n_states` (augmented states included). The error state ``e`` is that of the
    forward pass's *nominal* trajectory (``delta = computed - true``); with reset feedback the
    nominal is corrected after every epoch, so the estimate restarts from zero. Per epoch ``k``:

    ``e_k^- = phi_k e_{k-1} + w_k``, ``w_k ~ N(0, qd_k)`` (the prediction from the previous epoch's
    final state); the measurement updates give ``(x_post, P_post)``, the estimate of ``e_k^-``;
    the feedback shifts the nominal by the estimate (a known shift: ``P`` unchanged) and the
    damping loop maps the error by ``loop`` (``e <- loop e - G n``: a measured control
    ``u = -K_d z`` spent on the nominal); ``(x_final, P_final)`` is the result, the start of the
    next prediction (``states.csv``'s row). Rejected and withheld measurements are simply absent.

    Attributes
    ----------
    index : (N,) int64       epoch numbers, 0-based over the run
    t : (N,)                 epoch time [s] (the trajectory row at ``t`` shows the nominal before
                             the epoch's updates; the rows after it start from the final state)
    linked : (N,) bool       the prior of epoch ``k`` is ``phi_k`` applied to epoch ``k-1``'s final
                             state. False at the first epoch and where the engine re-initialised
                             part of the state inside the epoch (the heading from the GNSS course):
                             no information may flow backwards across it.
    phi : (N, n, n)          transition from the previous epoch's final state to this epoch (a gate
                             recovery's widening ``P <- D P D`` is in it: ``phi = D phi_model``,
                             ``qd = D qd_model D``)
    qd : (N, n, n)           its process noise (``phi = I``, ``qd = 0`` for an epoch at the same time)
    x_post : (N, n), P_post : (N, n, n)   after the epoch's measurement updates (the prior when
                             nothing was applied)
    loop : (N, n, n)         the damping loop's map of the error state (identity without one)
    x_final : (N, n), P_final : (N, n, n) after feedback and damping
    """

    index: np.ndarray
    t: np.ndarray
    linked: np.ndarray
    phi: np.ndarray
    qd: np.ndarray
    x_post: np.ndarray
    P_post: np.ndarray
    loop: np.ndarray
    x_final: np.ndarray
    P_final: np.ndarray

    def __len__(self) -> int:
        return int(self.t.shape[0])


class FilterHistory(ABC):
    """The forward pass's epochs, held on disk by the engine (constant memory, any run length).

    A smoother reads it in blocks (:meth:`blocks`, forwards or backwards); the blocks are
    :class:`FilterEpochs`.

    Attributes
    ----------
    n_epochs : int          number of filter epochs
    n_states : int          the error model's ``n_states``
    state_names : tuple     the error model's ``state_names``
    """

    n_epochs: int
    n_states: int
    state_names: tuple[str, ...]

    @abstractmethod
    def blocks(self, reverse: bool = False, size: int = 4096) -> Iterator[FilterEpochs]:
        """Consecutive blocks of at most ``size`` epochs: from the first epoch on, or, with
        ``reverse``, from the last epoch back (each block still in increasing order)."""


@dataclass(frozen=True)
class SmoothedEpochs:
    """A block of smoothed epochs, as a smoother yields them (any block order; ``index`` says which).

    Attributes
    ----------
    index : (N,) int64      epoch numbers (of :class:`FilterEpochs`)
    x_pre : (N, n)          smoothed estimate of ``e_k^-``: the error of the trajectory row at ``t_k``
                            (the nominal before the epoch's updates)
    x_final : (N, n)        smoothed estimate of the error of the nominal after the epoch
    P_final : (N, n, n)     its covariance: the error covariance of the smoothed solution
    """

    index: np.ndarray
    x_pre: np.ndarray
    x_final: np.ndarray
    P_final: np.ndarray


class Smoother(ABC):
    """Post-processing over the whole run (the ``smoother`` slot): ``pipeline.smoother``.

    After the forward pass the engine hands the smoother the epoch history it recorded
    (:class:`FilterHistory`); the smoother yields smoothed error states (:class:`SmoothedEpochs`).
    The engine applies them to the forward trajectory (``trajectory_smoothed.csv``, interpolated
    between epochs), writes ``states_smoothed.csv`` and scores ``metrics_smoothed``. The forward
    results are never changed.

    Attributes
    ----------
    keep_store : bool       keep the history on disk after the run (``smoother_store/`` in the
                            run directory); default False: removed
    """

    keep_store: bool = False

    @abstractmethod
    def smooth(self, history: FilterHistory) -> Iterator[SmoothedEpochs]:
        """Yield the smoothed estimate of every epoch of ``history`` (each exactly once).

        Read ``history`` in blocks; do not hold it whole (a 24 h drive has ~350 000 epochs).
        """
