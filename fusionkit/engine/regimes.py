"""The navigator's regimes (Fig. 2) and the time tolerance every part shares."""

from __future__ import annotations

from fusionkit.plugin import MODES

__all__ = ["MODES", "INIT", "COARSE", "FINE", "NAV", "PRED", "T_TOL"]

#: Regime codes, indices into :data:`MODES` (trajectory.csv's ``mode`` column holds the names).
INIT, COARSE, FINE, NAV, PRED = range(5)

#: Two times closer than this [s] are the same instant (IMU and GPS stamps carry rounding).
T_TOL = 1e-6
