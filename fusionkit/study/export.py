"""``fusionkit export RUN_DIR --format geojson|kml|gpx``: a run's trajectory for map tools.

What is written (docs/reports.md):

- the trajectory from navigation on (INIT and COARSE rows are the alignment's fixed output and
  are left out) as lines, split into segments by kind: ``navigation`` (GNSS applied),
  ``outage`` (inside a configured outage: GNSS withheld) and ``pred`` (no GNSS update applied
  outside the outages: too few satellites, low quality, rejected or missing fixes); each kind
  styled on its own; consecutive segments share their boundary point;
- the GNSS fixes as points, each with a ``status``: ``used``, ``withheld`` (inside an outage),
  ``rejected`` (by the innovation gate: report.json ``rejections``), ``not_applied`` (the
  filter stayed in PRED after it: low quality, too few satellites) or ``before_navigation``
  (during the alignment). The fixes are not in the run directory: they are read again from the
  inputs named in ``resolved.yaml`` (or simulated again), through the pipeline's own readers,
  as ``fusionkit report`` does; the status is derived from the run's files.

The line is thinned by distance: a point is kept each time the path has run ``spacing_m``
further (default 1 m), plus the first and last point of every segment, so standstills
collapse to one point and a 24 h drive at 100 Hz becomes ~1 point per metre driven.

Coordinates: WGS84 longitude/latitude in degrees (8 decimals, ~1 mm). Heights are the run's
ellipsoidal heights; GeoJSON and GPX carry them as the third coordinate / ``<ele>``, KML
clamps the line to the ground (its absolute altitudes are above mean sea level, which the run
does not know). GPX points carry no ``<time>``: the input files' time scale has no known
epoch; the run time ``t`` is in each fix's ``<desc>`` and each feature's properties instead.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

import numpy as np

from fusionkit.errors import InputError

__all__ = ["FORMATS", "Segment", "ExportData", "collect", "thin_by_distance", "cmd_export",
           "to_geojson", "to_kml", "to_gpx"]  # fmt: skip

FORMATS = {"geojson": ".geojson", "kml": ".kml", "gpx": ".gpx"}
#: Kinds of trajectory segment and their colours (``#rrggbb``).
SEGMENT_STYLE = {"navigation": "#2e86ab", "outage": "#c2185b", "pred": "#777777"}
SEGMENT_TITLE = {
    "navigation": "navigation (GNSS applied)",
    "outage": "configured outage (GNSS withheld)",
    "pred": "no GNSS applied (PRED)",
}
#: Statuses of a GNSS fix and their colours.
FIX_STYLE = {
    "used": "#555555",
    "withheld": "#c2185b",
    "rejected": "#d95f02",
    "not_applied": "#e6ab02",
    "before_navigation": "#bbbbbb",
}
NO_NAV_MODES = ("INIT", "COARSE")


@dataclass
class Segment:
    """One stretch of the trajectory of one kind: ``t``, ``lat_deg``, ``lon_deg``, ``h_m`` (N,)."""

    kind: str
    t: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    h_m: np.ndarray


@dataclass
class ExportData:
    """What an export writes: the run's name, the segments and the GNSS fixes."""

    name: str
    source: str
    segments: list[Segment]
    fixes: dict[str, np.ndarray] = field(default_factory=dict)  # t, lat_deg, lon_deg, h_m, status
    spacing_m: float = 1.0


def thin_by_distance(lat_rad: np.ndarray, lon_rad: np.ndarray, spacing_m: float) -> np.ndarray:
    """Indices kept: the first, every point where the path length crosses a multiple of
    ``spacing_m``, and the last (vectorised; a flat-earth step length, fine at metres)."""
    n = lat_rad.size
    if n <= 2 or spacing_m <= 0:
        return np.arange(n)
    from fusionkit.nav.earth import radii

    r_m, r_p = radii(lat_rad)
    dn = np.diff(lat_rad) * r_m[1:]
    de = np.diff(lon_rad) * r_p[1:] * np.cos(lat_rad[1:])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(dn, de))])
    bucket = np.floor(s / spacing_m)
    keep = np.flatnonzero(np.diff(bucket) > 0) + 1
    return np.unique(np.concatenate([[0], keep, [n - 1]]))


def _kinds(t: np.ndarray, mode: np.ndarray, windows: Sequence[tuple[float, float]]) -> np.ndarray:
    kind = np.full(t.size, "navigation", dtype=object)
    kind[mode == "PRED"] = "pred"
    for a, b in windows:
        kind[(t >= a) & (t <= b)] = "outage"
    return kind


def _segments(traj: Mapping[str, np.ndarray], windows: Sequence[tuple[float, float]],
              spacing_m: float) -> list[Segment]:  # fmt: skip
    t = traj["t"]
    nav = ~np.isin(traj["mode"], NO_NAV_MODES) & np.isfinite(traj["lat_rad"]) & np.isfinite(traj["lon_rad"])
    idx = np.flatnonzero(nav)
    if idx.size == 0:
        return []
    kind = _kinds(t[idx], traj["mode"][idx], windows)
    change = np.flatnonzero(kind[1:] != kind[:-1]) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [idx.size]])
    out = []
    for s, e in zip(starts, ends):
        # share the boundary point with the next segment: no hole in the line
        sel = idx[s : min(e + 1, idx.size)]
        lat, lon = traj["lat_rad"][sel], traj["lon_rad"][sel]
        k = sel[thin_by_distance(lat, lon, spacing_m)]
        out.append(Segment(str(kind[s]), t[k], np.degrees(traj["lat_rad"][k]),
                           np.degrees(traj["lon_rad"][k]), traj["h_m"][k]))  # fmt: skip
    return out


def fix_status(run: Any, t_fix: np.ndarray) -> np.ndarray:
    """The status of each GNSS fix at ``t_fix`` (module docstring), from the run's files."""
    traj = run.traj
    t, mode = traj["t"], traj["mode"]
    status = np.full(t_fix.size, "used", dtype=object)
    if t.size == 0:
        return status
    # the mode of the rows just after the fix: NAV when it was applied, PRED when not
    i = np.clip(np.searchsorted(t, t_fix, side="right"), 0, t.size - 1)
    after = mode[np.clip(i + 1, 0, t.size - 1)]
    status[after == "PRED"] = "not_applied"
    # the navigator skips the epochs before the last alignment row (they measure no state)
    pre = np.flatnonzero(np.isin(mode, NO_NAV_MODES))
    t_nav0 = float(t[pre[-1]]) - 1e-6 if pre.size else -np.inf
    status[t_fix < t_nav0] = "before_navigation"
    gnss = {"gps", "gnss"} | {str(k) for k in ((run.resolved.get("pipeline") or {}).get("aiding") or {})
                              if "gps" in str(k) or "gnss" in str(k)}  # fmt: skip
    rej = [r for r in (run.report.get("rejections") or []) if str(r.get("source")) in gnss]
    if rej and t_fix.size > 1:
        half = 0.5 * float(np.median(np.diff(t_fix)))
        tr = np.array([float(r["t"]) for r in rej])
        j = np.clip(np.searchsorted(t_fix, tr), 1, t_fix.size - 1)
        near = np.where(np.abs(t_fix[j] - tr) < np.abs(t_fix[j - 1] - tr), j, j - 1)
        ok = np.abs(t_fix[near] - tr) <= half
        status[near[ok]] = "rejected"
    for a, b in run.windows:
        status[(t_fix >= a) & (t_fix <= b)] = "withheld"
    return status


def collect(run_dir: Path, smoothed: bool = False, spacing_m: float = 1.0, fixes: bool = True) -> ExportData:
    """Read a run directory into what an export writes.

    Raises
    ------
    InputError
        Not a run directory; ``smoothed`` and no ``trajectory_smoothed.csv``.
    """
    from fusionkit.study.report import RunData, read_trajectory

    run_dir = Path(run_dir)
    src = run_dir / ("trajectory_smoothed.csv" if smoothed else "trajectory.csv")
    if smoothed and not src.exists():
        if not (run_dir / "trajectory.csv").exists():
            read_trajectory(run_dir / "trajectory.csv")  # the "not a run directory" error
        raise InputError(
            f"{src}: not found; --smoothed needs a run with a smoother (pipeline.smoother: {{name: rts}})"
        )
    run = RunData(run_dir, inputs=fixes, imu=False)
    traj = run.smoothed if smoothed and run.smoothed is not None else run.traj
    data = ExportData(run.name, src.name, _segments(traj, run.windows, spacing_m), spacing_m=spacing_m)
    gps = run.streams.get("gps")
    if gps is not None and len(gps["t"]):
        data.fixes = {
            "t": gps["t"],
            "lat_deg": np.degrees(gps["lat_rad"]),
            "lon_deg": np.degrees(gps["lon_rad"]),
            "h_m": gps["h_m"],
            "status": fix_status(run, gps["t"]),
        }
    return data


# ============================================================================ writers


def _fixes(data: ExportData) -> Iterator[tuple[float, float, float, float, str]]:
    f = data.fixes
    if not f:
        return
    ok = np.isfinite(f["lat_deg"]) & np.isfinite(f["lon_deg"])
    for i in np.flatnonzero(ok):
        h = float(f["h_m"][i])
        yield float(f["t"][i]), float(f["lat_deg"][i]), float(f["lon_deg"][i]), h, str(f["status"][i])


def to_geojson(data: ExportData) -> str:
    """A GeoJSON FeatureCollection (RFC 7946): LineStrings per segment and Points per fix, with
    simplestyle properties (``stroke``, ``marker-color``) that geojson.io and others draw."""
    feats: list[dict[str, Any]] = []
    for s in data.segments:
        coords: list[list[float]] = [
            [round(float(lo), 8), round(float(la), 8)] + ([round(float(h), 3)] if np.isfinite(h) else [])
            for la, lo, h in zip(s.lat_deg, s.lon_deg, s.h_m)
        ]
        if len(coords) < 2:
            coords = coords * 2  # a LineString needs two positions
        feats.append({
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": coords},
            "properties": {
                "kind": s.kind, "title": SEGMENT_TITLE[s.kind],
                "t_start": float(s.t[0]), "t_end": float(s.t[-1]),
                "stroke": SEGMENT_STYLE[s.kind], "stroke-width": 4 if s.kind != "navigation" else 2,
            },
        })  # fmt: skip
    for t, la, lo, h, st in _fixes(data):
        pos = [round(lo, 8), round(la, 8)] + ([round(h, 3)] if np.isfinite(h) else [])
        feats.append({
            "type": "Feature",
            "geometry": {"type": "Point", "coordinates": pos},
            "properties": {"kind": "gnss_fix", "status": st, "t": t,
                           "marker-color": FIX_STYLE[st], "marker-size": "small"},
        })  # fmt: skip
    doc = {
        "type": "FeatureCollection",
        "name": data.name,
        "fusionkit": {"run": data.name, "source": data.source, "spacing_m": data.spacing_m},
        "features": feats,
    }
    return json.dumps(doc, separators=(",", ":"), allow_nan=False) + "\n"


def _kml_color(rgb: str, alpha: str = "ff") -> str:
    """KML colours are aabbggrr."""
    return f"{alpha}{rgb[5:7]}{rgb[3:5]}{rgb[1:3]}"


def to_kml(data: ExportData) -> str:
    """A KML 2.2 document: a folder of styled LineStrings (clamped to the ground) and a folder
    per fix status of Points."""
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           '<kml xmlns="http://www.opengis.net/kml/2.2">', "<Document>",
           f"<name>{escape(data.name)}</name>",
           f"<description>fusionkit run {escape(data.name)} ({escape(data.source)})"
           "</description>"]  # fmt: skip
    for kind, rgb in SEGMENT_STYLE.items():
        w = 2 if kind == "navigation" else 4
        out.append(f'<Style id="seg-{kind}"><LineStyle><color>{_kml_color(rgb)}</color>'
                   f"<width>{w}</width></LineStyle></Style>")  # fmt: skip
    for st, rgb in FIX_STYLE.items():
        out.append(f'<Style id="fix-{st}"><IconStyle><color>{_kml_color(rgb)}</color><scale>0.5</scale>'
                   "<Icon><href>http://maps.google.com/mapfiles/kml/shapes/shaded_dot.png</href></Icon>"
                   "</IconStyle><LabelStyle><scale>0</scale></LabelStyle></Style>")  # fmt: skip
    out.append("<Folder><name>trajectory</name>")
    for s in data.segments:
        coords = " ".join(f"{lo:.8f},{la:.8f}" for la, lo in zip(s.lat_deg, s.lon_deg))
        if len(s.t) < 2:
            coords = f"{coords} {coords}"
        out.append(
            f"<Placemark><name>{escape(SEGMENT_TITLE[s.kind])}</name>"
            f"<description>t {s.t[0]:.3f} to {s.t[-1]:.3f} s</description>"
            f"<styleUrl>#seg-{s.kind}</styleUrl><LineString><tessellate>1</tessellate>"
            f"<altitudeMode>clampToGround</altitudeMode><coordinates>{coords}</coordinates>"
            "</LineString></Placemark>"
        )
    out.append("</Folder>")
    by: dict[str, list[str]] = {}
    for t, la, lo, _h_m, st in _fixes(data):
        by.setdefault(st, []).append(
            f"<Placemark><name>{t:.3f}</name><styleUrl>#fix-{st}</styleUrl>"
            f"<Point><coordinates>{lo:.8f},{la:.8f}</coordinates></Point></Placemark>"
        )
    for st in FIX_STYLE:
        if st in by:
            out += [f"<Folder><name>GNSS fixes: {st.replace('_', ' ')}</name>", *by[st], "</Folder>"]
    out += ["</Document>", "</kml>", ""]
    return "\n".join(out)


def to_gpx(data: ExportData) -> str:
    """A GPX 1.1 file: one track per segment kind (``<type>`` the kind), one ``<trkseg>`` per
    segment, and a waypoint per GNSS fix (``<type>`` its status)."""
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           '<gpx version="1.1" creator="fusionkit" xmlns="http://www.topografix.com/GPX/1/1">',
           f"<metadata><name>{escape(data.name)}</name>"
           f"<desc>fusionkit run {escape(data.name)} ({escape(data.source)}); "
           "ele: ellipsoidal height</desc></metadata>"]  # fmt: skip
    for t, la, lo, h, st in _fixes(data):
        ele = f"<ele>{h:.3f}</ele>" if np.isfinite(h) else ""
        out.append(f'<wpt lat="{la:.8f}" lon="{lo:.8f}">{ele}<name>{t:.3f}</name>'
                   f"<desc>GNSS fix at t = {t:.3f} s: {st}</desc><type>{st}</type></wpt>")  # fmt: skip
    for kind in SEGMENT_STYLE:
        segs = [s for s in data.segments if s.kind == kind]
        if not segs:
            continue
        out.append(f"<trk><name>{escape(SEGMENT_TITLE[kind])}</name><type>{kind}</type>")
        for s in segs:
            pts = "".join(
                f'<trkpt lat="{la:.8f}" lon="{lo:.8f}">'
                + (f"<ele>{h:.3f}</ele>" if np.isfinite(h) else "")
                + "</trkpt>"
                for la, lo, h in zip(s.lat_deg, s.lon_deg, s.h_m)
            )
            out.append(f"<trkseg>{pts}</trkseg>")
        out.append("</trk>")
    out += ["</gpx>", ""]
    return "\n".join(out)


WRITERS = {"geojson": to_geojson, "kml": to_kml, "gpx": to_gpx}


def cmd_export(
    run_dir: Path, fmt: str, smoothed: bool = False, out: Path | None = None, spacing_m: float = 1.0
) -> int:
    """``fusionkit export RUN_DIR --format F [--smoothed] [--out FILE] [--spacing-m M]``.

    Writes ``RUN_DIR/trajectory[_smoothed].<ext>`` unless ``out`` is given; returns 0.
    """
    if fmt not in WRITERS:
        raise InputError(f"export --format {fmt}: expected one of {', '.join(WRITERS)}")
    if not spacing_m >= 0:
        raise InputError(f"export --spacing-m {spacing_m}: expected a distance >= 0 [m]")
    data = collect(Path(run_dir), smoothed, spacing_m)
    stem = "trajectory_smoothed" if smoothed else "trajectory"
    path = Path(out) if out is not None else Path(run_dir) / f"{stem}{FORMATS[fmt]}"
    path.write_text(WRITERS[fmt](data), encoding="utf-8")
    n_pts = sum(len(s.t) for s in data.segments)
    n_fix = len(data.fixes.get("t", ()))
    print(f"fusionkit export: {path} ({len(data.segments)} segments, {n_pts} points, {n_fix} GNSS fixes)",
          file=sys.stderr)  # fmt: skip
    return 0
