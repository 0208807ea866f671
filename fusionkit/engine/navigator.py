"""The navigator: the regimes of Fig. 2 over a streamed IMU.

It works per filter epoch (every aiding epoch, and at least ``filter.propagation_hz``),
never per IMU sample in Python: the mechanization plugin propagates each block of samples
in one call. Its parts: :class:`~fusionkit.engine.schedule.EpochScheduler` (when),
:class:`~fusionkit.engine.ekf.Ekf` (predict, gate, update, recovery),
:class:`~fusionkit.engine.control.DampingController` (the control signal),
:class:`~fusionkit.engine.initialiser.Initialiser` (INIT/COARSE/FINE, heading) and
:class:`~fusionkit.engine.recorder.RunRecorder` (what is counted and written). The
plugins are reached only through :mod:`fusionkit.plugin`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from fusionkit._jit import ensure_numba
from fusionkit._jit import navigator as _nk
from fusionkit.constants import G0
from fusionkit.engine.assembly import Assembled, declination_deg
from fusionkit.engine.control import DampingController
from fusionkit.engine.ekf import Ekf
from fusionkit.engine.initialiser import Initialiser
from fusionkit.engine.inputs import Inputs, withheld_mask
from fusionkit.engine.recorder import RunRecorder, TrajectoryWriter
from fusionkit.engine.regimes import COARSE, FINE, MODES, NAV, PRED, T_TOL
from fusionkit.engine.schedule import EpochScheduler, median_interval
from fusionkit.errors import InputError
from fusionkit.io.timescale import check_coverage, check_overlap
from fusionkit.nav.errormodel import apply_control
from fusionkit.plugin import NAV_STATE_NAMES, AidingSource, EpochContext, StreamData

__all__ = ["Navigator", "DEFAULT_MAX_GAP_S"]

#: ``inputs.imu.max_gap_s`` when not given (simulated inputs): the longest IMU gap a run bridges [s].
DEFAULT_MAX_GAP_S = 10.0


class Navigator:
    """The regimes of Fig. 2 over a streamed IMU.

    Parameters
    ----------
    asm : the assembled pipeline
    inputs : the streams
    windows : GNSS outages ``[(t0, t1), ...]`` [s]: fixes of ``gnss`` sources withheld
    out : the trajectory writer
    rec : the run recorder
    """

    def __init__(
        self,
        asm: Assembled,
        inputs: Inputs,
        windows: list[tuple[float, float]],
        out: TrajectoryWriter,
        rec: RunRecorder,
    ):
        cfg = asm.config
        self.asm = asm
        self.cfg = cfg
        self.inputs = inputs
        self.windows = windows
        self.out = out
        self.rec = rec
        self.model = model = asm.error_model
        self.noise = asm.imu_model.noise()
        ensure_numba()  # plugins' kernels() then get compiled dispatchers, not lazy wrappers
        self.k = model.kernels(self.noise)
        self.feedback = cfg.filter.feedback
        nav_idx = np.array([model.index(nm) for nm in NAV_STATE_NAMES])
        self.ekf = Ekf(
            model.n_states, nav_idx, cfg.filter.gate_probability, cfg.filter.recovery_rejections, rec,
            recovery_bridge_s=float(getattr(cfg.filter, "recovery_bridge_s", 60.0)),
        )
        self.init = Initialiser(asm.alignment, model, self.noise, rec)
        self._bias: tuple[np.ndarray, np.ndarray] | None = None
        self._buf_theta = np.empty((0, 3))
        self._nominal_dt: float | None = None
        self._last_rates = (np.zeros(3), np.array([0.0, 0.0, -G0]))
        imu_cfg = getattr(cfg.inputs, "imu", None)
        self.max_gap_s = float(getattr(imu_cfg, "max_gap_s", None) or DEFAULT_MAX_GAP_S)
        self._buf_vel = np.empty((0, 3))
        self.stats = np.zeros(10)
        self.f_b = np.array([0.0, 0.0, -G0])  # level and at rest until the first block says otherwise
        self.omega_last = np.zeros(3)
        self.ctx = EpochContext()
        # the standstill detector: the first source that defines standstill sets the thresholds
        still = [th for th in (s.standstill_thresholds() for s in asm.aiding.values()) if th is not None]
        self.still_gyro, self.still_acc = (float(still[0][0]), float(still[0][1])) if still else (0.01, 0.05)
        #: called with the last time of each IMU block processed (a progress display); None: not
        self.progress: Callable[[float], None] | None = None

    # -- binding the sources --
    def _bind_sources(self) -> tuple[StreamData | None, StreamData | None]:
        """Bind every source to its stream (GNSS without its withheld fixes); returns the GNSS
        and magnetometer streams the alignment sees."""
        streams = self.inputs.streams
        damping: list[AidingSource] = []
        updates: list[tuple[str, AidingSource]] = []
        self.pseudo: list[tuple[str, AidingSource]] = []
        withheld: dict[int, np.ndarray] = {}
        gnss_seen: StreamData | None = None
        gnss_full: StreamData | None = None
        for key, src in self.asm.aiding.items():
            stream = src.stream
            data = streams.get(stream) if stream and stream != "reference" else None
            if stream and data is None:
                raise InputError(
                    f"pipeline.aiding.{key}: needs the {stream} stream, but inputs.{stream} is not given"
                )
            held = np.zeros(0)
            if src.gnss and data is not None:
                mask = withheld_mask(data.t, self.windows)
                held = data.t[mask]
                if gnss_full is None:
                    gnss_full = data
                data = data.select(~mask) if mask.any() else data
                if gnss_seen is None:
                    gnss_seen = data
            src.bind(data)
            if src.role == "damping":
                damping.append(src)
            elif src.epochs() is None:
                self.pseudo.append((key, src))
            else:
                if len(held):
                    withheld[len(updates)] = held
                updates.append((key, src))
        self.sched = EpochScheduler(updates, withheld, 1.0 / self.cfg.filter.propagation_hz)
        self.control = DampingController(self.asm.damping, self.model, damping, self.feedback, self.rec)
        if gnss_full is None:
            gnss_full = streams.get("gps")
        if gnss_full is not None:
            self.rec.counts["gps_epochs"] = int(len(gnss_full))
        self.gps_interval = median_interval(gnss_full.t) if gnss_full is not None else 1.0
        self.t_gps_due = self.t_gps_applied = -math.inf
        return (gnss_seen if gnss_seen is not None else streams.get("gps")), streams.get("magnetometer")

    # -- the run --
    def run(self) -> dict[str, Any]:
        cfg = self.cfg
        rec = self.rec
        streams = self.inputs.streams
        gps, mag = self._bind_sources()
        blocks = iter(self.inputs.imu_blocks)
        first = next(blocks, None)
        if first is None or len(first) == 0:
            raise InputError("inputs.imu: no IMU samples")
        first = self._compensate(first)
        # one time scale across streams: an aiding stream that misses the IMU's span is a config or
        # file error (GPS time vs UTC vs a receiver counter), not something to navigate through
        spans = {"imu": (float(first.t[0]), math.inf)}
        imu_dt = 1.5 * float(np.median(np.diff(first.t))) if len(first) > 1 else 0.0
        names = {"imu": first.source or "inputs.imu"}
        for name, data in streams.items():
            if len(data):
                spans[name] = (float(data.t[0]), float(data.t[-1]))
                names[name] = data.source or f"inputs.{name}"
        check_overlap(spans, names)  # what is known before the stream ends: nothing ends before it
        aligned = self.init.align(
            first, blocks, self._compensate, gps, mag, math.radians(declination_deg(cfg))
        )
        del mag, gps
        # the bound sources keep what they need (thinned); the raw streams can go (24 h drives)
        keep = {"reference", "gps", *(s.stream for s in self.asm.aiding.values() if s.gnss)}
        for name in [n for n in streams if n not in keep]:
            streams.pop(name)
        res = aligned.result
        self.align_info = dict(res.info)
        self.gyro_cal = np.asarray(res.gyro_bias_b, float).copy()
        self.acc_cal = np.asarray(res.acc_bias_b, float).copy()
        nav = np.asarray(res.nav, float).copy()
        # INIT / COARSE rows: the alignment result (no navigation yet)
        pre = aligned.coarse
        self.out.write(pre.t, np.repeat(nav[None, :], len(pre), axis=0), np.full(len(pre), COARSE, np.int8))
        rec.regime_time["COARSE"] = float(pre.t[-1] - pre.t[0])
        rec.counts["imu_samples"] += len(pre)
        self._alignment_gaps(pre)
        self.ekf.x = np.zeros(self.model.n_states)
        self.ekf.P = self.init.initial_covariance(res, cfg, nav)
        self.nav = nav
        self.t_fine = aligned.t_fine
        self.t_last = float(pre.t[-1])
        self.t_prev_sample = float(pre.t[-1])
        # aiding epochs before navigation starts (inside COARSE) measure no state of the filter:
        # skip them, else each is applied at the COARSE-end state (a moving car's fixes stacked)
        rec.counts["epochs_before_navigation"] = self.sched.skip_until(self.t_last)
        self.mode = FINE if self.t_fine > self.t_last else NAV  # an alignment without FINE (in motion)
        self.control.reset()
        self.asm.mechanization.reset()
        for block in _chain([aligned.rest], (self._compensate(b) for b in blocks)):
            if len(block):
                self._process_block(block)
                if self.progress is not None:
                    self.progress(float(block.t[-1]))
        self.out.close()
        # the IMU's real span is known now (it is streamed): no or little overlap is an error,
        # a partial one a counted warning (the aiding epochs outside the IMU's span are not used)
        spans["imu"] = (spans["imu"][0], self.t_prev_sample)
        outside = check_coverage(spans, names, tolerance_s=imu_dt)
        if outside:
            rec.counts["outside_imu_span_s"] = outside
            for stream, seconds in outside.items():
                rec.warn(
                    f"inputs.{stream}.outside_imu_span",
                    1,
                    f"inputs.{stream}: {seconds:g} s outside the IMU's time span, not used",
                    seconds=seconds,
                )
        return rec.report(self.asm.aiding, self.align_info, self.ekf.P)

    def _compensate(self, block: StreamData) -> StreamData:
        g = block.columns["gyro_radps"]
        a = block.columns["acc_mps2"]
        bad = ~(np.isfinite(g).all(axis=1) & np.isfinite(a).all(axis=1))
        if bad.any():
            self.rec.counts["imu_nonfinite"] += int(bad.sum())
            block = block.select(~bad)
            g = block.columns["gyro_radps"]
            a = block.columns["acc_mps2"]
        g, a = self.asm.imu_model.compensate(g, a)
        block.columns["gyro_radps"], block.columns["acc_mps2"] = g, a
        return block

    def _process_block(self, block: StreamData) -> None:
        t = block.t
        n = len(t)
        self.rec.counts["imu_samples"] += n
        # increments: samples are averages over the interval ending at t
        dt = np.empty(n)
        dt[0] = t[0] - self.t_prev_sample
        dt[1:] = t[1:] - t[:-1]
        if (dt <= 0).any():
            k = int(np.argmin(dt))
            raise InputError(f"{block.source or 'inputs.imu'}: IMU time not increasing at t={t[k]:.6f}")
        if n >= 16 or self._nominal_dt is None:
            self._nominal_dt = float(np.median(dt))
        gaps = dt > 5 * self._nominal_dt
        gyro = np.ascontiguousarray(block.columns["gyro_radps"], dtype=np.float64)
        acc = np.ascontiguousarray(block.columns["acc_mps2"], dtype=np.float64)
        gap_at: list[int] = []
        if gaps.any():
            gap_at = np.flatnonzero(gaps).tolist()
            gyro, acc = self._bridge_gaps(block, gap_at, dt, gyro, acc)
        self.t_prev_sample = float(t[-1])
        self._last_rates = (gyro[-1].copy(), acc[-1].copy())
        if self._buf_theta.shape[0] < n:
            self._buf_theta = np.empty((n, 3))
            self._buf_vel = np.empty((n, 3))
        out = np.empty((n, 10))
        modes = np.empty(n, np.int8)
        sched = self.sched
        i = 0
        while i < n:
            t_next = sched.next_time(self.t_last, self.mode)
            j = int(np.searchsorted(t, t_next + T_TOL, side="right")) - 1
            if j < i:
                if gaps[i]:
                    # the epoch falls inside an IMU gap, where there is no INS state: the aiding
                    # epochs of the gap are dropped (told), the gap is integrated as one step over
                    # its length, and the next epoch is at the first sample after it
                    self._skip_gap_epochs(float(t[i]))
                    self._propagate(i, i + 1, dt, gyro, acc, out, modes, gap_at)
                    self._epoch(float(t[i]), float(t[i]))
                    i += 1
                    continue
                # the epoch falls before this sample: process it at the current state
                self._epoch(t_next, self.t_last)
                continue
            last = j >= n - 1 and t_next > t[-1] + T_TOL
            if last:
                j = n - 1
            self._propagate(i, j + 1, dt, gyro, acc, out, modes, gap_at)
            if last:
                break
            self._epoch(t_next, float(t[j]))
            i = j + 1  # rows after a correction show the corrected state from the next sample on
        self.out.write(t, out, modes)

    def _propagate(
        self,
        i0: int,
        i1: int,
        dt: np.ndarray,
        gyro: np.ndarray,
        acc: np.ndarray,
        out: np.ndarray,
        modes: np.ndarray,
        gap_at: list[int] | None = None,
    ) -> None:
        """Mechanize samples ``i0..i1-1`` in one call, with the current sensor-error estimates removed.

        At a gap sample (index in ``gap_at``) the mechanization is restarted (its coning and
        sculling history belongs to samples before the gap), so the range is split there."""
        if gap_at:
            cuts = [g for g in gap_at if i0 <= g < i1]
            if cuts:
                a = i0
                for g in cuts:
                    if g > a:
                        self._propagate(i0=a, i1=g, dt=dt, gyro=gyro, acc=acc, out=out, modes=modes)
                    self.asm.mechanization.reset()
                    a = g
                self._propagate(i0=a, i1=i1, dt=dt, gyro=gyro, acc=acc, out=out, modes=modes)
                return
        k = i1 - i0
        if self._bias is None:  # the sensor-error estimate changes only at an update
            gb, ab = self.k.sensor_errors(self.nav, self.ekf.x)
            self._bias = (self.gyro_cal + gb, self.acc_cal + ab)
        dtheta = self._buf_theta[:k]
        dvel = self._buf_vel[:k]
        _nk.compensate_increments(
            dt, gyro, acc, i0, i1, self._bias[0], self._bias[1], dtheta, dvel, self.stats
        )
        self.nav = self.asm.mechanization.propagate(self.nav, dt[i0:i1], dtheta, dvel, out[i0:i1])
        if self.feedback == "output":
            x = self.ekf.x
            if np.any(x):  # output feedback: the INS runs on, its output is corrected by the estimate
                correct = self.k.correct
                for r in range(i0, i1):
                    out[r] = correct(out[r], x)
        modes[i0:i1] = self.mode
        self.omega_last = gyro[i1 - 1]

    def _bridge_gaps(
        self, block: StreamData, gap_at: list[int], dt: np.ndarray, gyro: np.ndarray, acc: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """IMU gaps (an interval > 5 nominal): integrated over their true length, with the mean
        of the rates before and after the gap, or an error above ``inputs.imu.max_gap_s``."""
        t = block.t
        src = block.source or "inputs.imu"
        longest = max(gap_at, key=lambda g: dt[g])
        nominal = self._nominal_dt or 0.0
        missing = float(dt[longest]) - nominal  # the last sample covers its own interval
        if missing > self.max_gap_s:
            raise InputError(
                f"{src}: IMU gap of {missing:.3f} s before t={t[longest]:.6f} is longer than "
                f"inputs.imu.max_gap_s = {self.max_gap_s:g} s (the INS cannot bridge it)"
            )
        gyro = gyro.copy()
        acc = acc.copy()
        for g in gap_at:
            g_prev, a_prev = (gyro[g - 1], acc[g - 1]) if g > 0 else self._last_rates
            gyro[g] = 0.5 * (gyro[g] + g_prev)
            acc[g] = 0.5 * (acc[g] + a_prev)
            self.rec.warn(
                "imu.gap",
                1,
                "IMU gaps > 5 samples integrated over their length (mean rate, mechanization restarted)",
                t=float(t[g]),
            )
        c = self.rec.counts
        c["imu_gaps"] += len(gap_at)
        lost = float(dt[gap_at].sum()) - len(gap_at) * nominal
        c["imu_gap_s"] = round(c.get("imu_gap_s", 0.0) + lost, 6)
        c["imu_gap_max_s"] = round(max(c.get("imu_gap_max_s", 0.0), missing), 6)
        return gyro, acc

    def _alignment_gaps(self, pre: StreamData) -> None:
        """IMU gaps inside INIT/COARSE: the alignment averages what it has (the vehicle is at
        rest, no motion is lost), so they are only told, or stop the run above ``max_gap_s``."""
        if len(pre) and "gyro_radps" in pre.columns:
            self._last_rates = (pre.columns["gyro_radps"][-1].copy(), pre.columns["acc_mps2"][-1].copy())
        if len(pre) < 3:
            return
        dt = np.diff(pre.t)
        self._nominal_dt = nominal = float(np.median(dt))
        big = np.flatnonzero(dt > 5 * nominal)
        if len(big) == 0:
            return
        k = int(big[np.argmax(dt[big])])
        if dt[k] - nominal > self.max_gap_s:
            raise InputError(
                f"{pre.source or 'inputs.imu'}: IMU gap of {dt[k] - nominal:.3f} s before "
                f"t={pre.t[k + 1]:.6f} "
                f"is longer than inputs.imu.max_gap_s = {self.max_gap_s:g} s"
            )
        self.rec.counts["imu_gaps"] += len(big)
        for g in big:
            self.rec.warn("imu.gap_alignment", 1, "IMU gaps in the coarse alignment (at rest: averaged over)",
                          t=float(pre.t[g + 1]))

    def _skip_gap_epochs(self, t_after: float) -> None:
        """Drop the aiding epochs inside an IMU gap that ends at ``t_after`` (told as a warning)."""
        sched = self.sched
        p0 = sched.ptr
        sched.skip_until(t_after)
        if sched.ptr > p0:
            self.rec.warn(
                "imu.gap_aiding_epochs",
                sched.ptr - p0,
                "aiding epochs inside IMU gaps not used (no INS state there)",
                t=t_after,
            )

    # -- one filter epoch --
    def _epoch(self, t_epoch: float, t_state: float) -> None:
        rec = self.rec
        ekf = self.ekf
        model = self.model
        init = self.init
        rec.counts["epochs"] += 1
        dt_e = t_state - self.t_last if t_state > self.t_last else 0.0
        st = self.stats
        dcm_nb, f_n, stationary = _nk.epoch_prep(self.nav, st, self.f_b, self.still_gyro, self.still_acc)
        rec.regime_time[MODES[self.mode]] += st[3]
        # 1. the prediction over the block, fused with the first update of the epoch
        if dt_e > 0:
            ekf.pending = self.k.system(self.nav, f_n, dt_e)
        # regime: FINE until t_fine, then navigation
        if self.mode == FINE and t_state >= self.t_fine:
            rec.event(t_state, "FINE done")
            self.mode = NAV
        ctx = self.ctx
        ctx.mode = MODES[self.mode]
        ctx.t = t_state
        ctx.dcm_nb = dcm_nb
        ctx.stationary = stationary
        ctx.omega_ib_b = self.omega_last
        ctx.f_b = self.f_b
        # 2. measurements of this epoch
        gps_applied = False
        gps_due = False
        sched = self.sched
        while (ev := sched.pop_due(t_epoch)) is not None:
            s, k, tm, withheld = ev
            key, src = sched.sources[s]
            is_gnss = sched.is_gnss[s]
            if is_gnss:
                gps_due = True
                self.t_gps_due = tm
                if withheld:
                    rec.counts["gps_withheld"] += 1
                    continue
            ctx.dt_extrap = tm - t_state
            meas = src.measure(k, self.nav, model, ctx)
            if is_gnss and init.heading_pending and meas is not None:
                if ekf.predict():
                    self._bias = None
                self.nav = init.heading_from_course(self.nav, ekf, src.fix(k), self.mode == FINE)
                self._bias = None
                ctx.dcm_nb = dcm_nb = _nk.dcm_from_quat1(self.nav[6:10])
                meas = src.measure(k, self.nav, model, ctx)
            if meas is None:
                continue
            applied, rejected = ekf.update(meas, key, True, src.fix(k) if is_gnss else None)
            self._bias = None
            if is_gnss:
                if rejected:
                    rec.counts["gps_rejected"] += 1
                if applied:
                    gps_applied = True
                    self.t_gps_applied = tm
                    rec.counts["gps_used"] += 1
        ctx.dt_extrap = 0.0
        for key, src in self.pseudo:
            if src.active_modes is not None and ctx.mode not in src.active_modes:
                continue
            meas = src.measure(0, self.nav, model, ctx)
            if meas is not None:
                ekf.update(meas, key, False)
                self._bias = None
        if ekf.predict():  # an epoch without measurements still propagates
            self._bias = None
        if rec.smoothing is not None:  # the smoother's history: the estimate after the updates
            rec.smoothing.updated(ekf)
        # 3. feedback of the estimate into the INS (reset), or of its sensor part only (output)
        if self.feedback == "reset":
            self.nav, ekf.x, ekf.P = self.k.feedback(self.nav, ekf.x, ekf.P, self.gyro_cal, self.acc_cal)
            # the sensor states are reset: the whole sensor-error estimate is in the calibration
            self._bias = (self.gyro_cal, self.acc_cal)
        else:
            ekf.x, ekf.P = self.k.move_sensor_errors(self.nav, ekf.x, ekf.P, self.gyro_cal, self.acc_cal)
            self._bias = None
        # regime for the rows that follow
        if self.mode != FINE:
            # NAV while the last GPS epoch was applied; PRED from a GPS epoch that was not (absent,
            # withheld, low quality, rejected) or when GPS epochs stop coming
            if gps_due:
                new_mode = NAV if gps_applied else PRED
            elif t_state - max(self.t_gps_due, self.t_gps_applied) > 1.5 * self.gps_interval:
                new_mode = PRED
            else:
                new_mode = self.mode
            if new_mode != self.mode:
                rec.event(t_state, f"{MODES[self.mode]}->{MODES[new_mode]}")
            self.mode = new_mode
        # 4. damping control for the next block
        u = self.control.step(self.mode, dt_e, f_n, st, gps_applied, self.nav, ekf, ctx)
        if u is not None:
            self.nav = apply_control(self.nav, u, dt_e)
            self._bias = None  # the loop moved the estimate
        if rec.smoothing is not None:  # ... and after feedback and damping
            rec.smoothing.finished(t_state, ekf, self.control.loop, init.heading_pending)
        if rec.keep_states:
            rec.state_row(t_state, ekf.x, ekf.P)
        if dt_e > 0:
            self.t_last = t_state
        st[:] = 0.0


def _chain(first: list[StreamData], rest: Iterator[StreamData]) -> Iterator[StreamData]:
    yield from first
    yield from rest
