"""The progress display of ``fusionkit run`` on a terminal.

Shown only when stderr is a terminal and the run has lasted :data:`DELAY_S` seconds (a short
run prints nothing extra); quiet otherwise (a pipe, a log file, CI). With the ``progress``
extra (tqdm) it is tqdm's bar; without it a plain ``\\r`` line. Progress is measured in the
input's seconds: the last IMU time processed against the end of the aiding streams (or of
the reference), which is the IMU's end on any sensible recording.
"""

from __future__ import annotations

import math
import sys
import time
from typing import IO, Any

__all__ = ["RunProgress", "DELAY_S"]

#: Seconds of wall time before anything is shown.
DELAY_S = 3.0


class RunProgress:
    """``update(t, t_start, t_end)`` per IMU block, ``close()`` at the end.

    Parameters
    ----------
    stream : where to draw (default stderr); nothing is drawn unless it is a terminal
    delay_s : wall time before the display appears
    use_tqdm : use tqdm when installed (False: the plain line)
    min_interval_s : the plain line is redrawn at most this often
    """

    def __init__(
        self,
        stream: IO[str] | None = None,
        delay_s: float = DELAY_S,
        use_tqdm: bool = True,
        min_interval_s: float = 0.5,
    ) -> None:
        self.min_interval_s = min_interval_s
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.delay_s = delay_s
        self.t_wall0 = time.perf_counter()
        self.t0: float | None = None
        self._bar: Any = None
        self._drawn = False
        self._last_draw = -math.inf
        self._tqdm: Any = None
        if self.enabled and use_tqdm:
            try:
                from tqdm import tqdm

                self._tqdm = tqdm
            except ImportError:
                self._tqdm = None

    def update(self, t: float, t_start: float, t_end: float) -> None:
        if not self.enabled:
            return
        if self.t0 is None:
            self.t0 = t_start if math.isfinite(t_start) and t_start <= t else t
        now = time.perf_counter()
        elapsed = now - self.t_wall0
        if elapsed < self.delay_s:
            return
        total = t_end - self.t0 if math.isfinite(t_end) and t_end > self.t0 else math.nan
        done = min(t - self.t0, total) if math.isfinite(total) else t - self.t0
        if self._tqdm is not None:
            if self._bar is None:
                self._bar = self._tqdm(
                    total=round(total) if math.isfinite(total) else None,
                    unit="s",
                    desc="run (input seconds)",
                    file=self.stream,
                    dynamic_ncols=True,
                    leave=False,
                )
            self._bar.update(max(0, round(done) - self._bar.n))
            return
        if now - self._last_draw < self.min_interval_s:
            return
        self._last_draw = now
        self.stream.write("\r" + self.line(done, total, elapsed))
        self.stream.flush()
        self._drawn = True

    @staticmethod
    def line(done: float, total: float, elapsed: float) -> str:
        """The plain line: ``run [#####     ]  43%  3712/8640 s of input  12 s, ETA 0m16s``."""
        if math.isfinite(total) and total > 0:
            frac = max(0.0, min(1.0, done / total))
            width = 30
            eta = elapsed * (1.0 - frac) / frac if frac > 0 else math.nan
            eta_s = f"{int(eta) // 60}m{int(eta) % 60:02d}s" if math.isfinite(eta) else "--"
            return (
                f"run [{'#' * int(round(frac * width)):<{width}}] {100 * frac:3.0f}%  "
                f"{done:.0f}/{total:.0f} s of input  {elapsed:.0f} s, ETA {eta_s}"
            )
        return f"run: {done:.0f} s of input in {elapsed:.0f} s"

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        if self._drawn:
            self.stream.write("\r\033[K")  # clear the line: the summary follows
            self.stream.flush()
            self._drawn = False
