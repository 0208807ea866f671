"""``fusionkit export``: GeoJSON, KML and GPX of a run, read back with parsing libraries
(geojson-pydantic, fastkml and an XML parse, gpxpy: the ``dev`` extra) and checked against
the run's own files."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from fusionkit.cli.main import main
from fusionkit.errors import InputError
from fusionkit.study.export import collect, thin_by_distance

from .test_report import PRED_STRETCH, WINDOWS, make_run

gpxpy = pytest.importorskip("gpxpy", reason="gpxpy (dev extra) is not installed")
geojson_pydantic = pytest.importorskip("geojson_pydantic", reason="geojson-pydantic (dev extra)")
fastkml = pytest.importorskip("fastkml", reason="fastkml (dev extra) is not installed")

KML = "{http://www.opengis.net/kml/2.2}"
#: the hand-made run: GNSS at 1 Hz over 0..180 s; 21 + 21 fixes inside the outages; COARSE to
#: 10 s (fixes 0..9 s before navigation); one GNSS rejection at 95 s
WITHHELD = 42
BEFORE_NAV = 10


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_run(tmp_path_factory.mktemp("export"))


def _export(run_dir: Path, fmt: str, *extra: str) -> Path:
    out = run_dir / f"out_{fmt}{'_'.join(extra).replace('-', '')}.{fmt}"
    assert main(["export", str(run_dir), "--format", fmt, "--out", str(out), *extra]) == 0
    return out


def _within(t0: float, t1: float, windows) -> bool:
    return any(a - 1e-6 <= t0 and t1 <= b + 1e-6 for a, b in windows)


def test_segments_and_fix_statuses_follow_the_run(run_dir):
    data = collect(run_dir)
    kinds = [s.kind for s in data.segments]
    assert kinds == ["navigation", "outage", "navigation", "pred", "navigation", "outage", "navigation"]
    for s in data.segments:
        assert s.t[0] >= 10.0 - 1e-9  # nothing of the alignment (COARSE)
        if s.kind == "outage":  # its last point is the next segment's first
            assert _within(s.t[0], s.t[-2], WINDOWS) and not _within(s.t[-1], s.t[-1], WINDOWS)
    pred = next(s for s in data.segments if s.kind == "pred")
    assert pred.t[0] == pytest.approx(PRED_STRETCH[0] + 0.1) and pred.t[-1] == pytest.approx(110.1)
    # consecutive segments share their boundary point: the line has no hole
    for a, b in zip(data.segments, data.segments[1:]):
        assert a.t[-1] == b.t[0] and a.lat_deg[-1] == b.lat_deg[0]
    st = list(data.fixes["status"])
    assert st.count("withheld") == WITHHELD
    assert st.count("before_navigation") == BEFORE_NAV
    assert st.count("rejected") == 1 and data.fixes["t"][st.index("rejected")] == 95.0
    assert st.count("not_applied") == 10  # 100..109 s: PRED after each of them


def test_thinning_keeps_a_point_per_spacing(run_dir):
    full = collect(run_dir, spacing_m=0.0)
    thin = collect(run_dir, spacing_m=5.0)
    n_full = sum(len(s.t) for s in full.segments)
    n_thin = sum(len(s.t) for s in thin.segments)
    # 170 s at 10 m/s is 1700 m: about 340 points at 5 m, plus each segment's ends
    assert 1700 / 5 <= n_thin <= 1700 / 5 + 2 * len(thin.segments) + 2
    assert n_full == 1700 + len(full.segments)  # 0.1 s rows from 10 s on, boundaries shared
    # standstill collapses: a track that does not move keeps its first and last point
    lat = np.full(1000, math.radians(45.0))
    assert list(thin_by_distance(lat, lat * 0, 1.0)) == [0, 999]


def test_geojson_is_a_valid_feature_collection(run_dir):
    path = _export(run_dir, "geojson")
    doc = json.loads(path.read_text())
    fc = geojson_pydantic.FeatureCollection.model_validate(doc)
    lines = [f for f in fc.features if f.geometry.type == "LineString"]
    points = [f for f in fc.features if f.geometry.type == "Point"]
    assert [f.properties["kind"] for f in lines][:2] == ["navigation", "outage"]
    assert len(points) == 181
    styles = {f.properties["kind"]: f.properties["stroke"] for f in lines}
    assert len(set(styles.values())) == 3  # each kind styled on its own
    lon, lat, h = lines[0].geometry.coordinates[0]
    assert 44.7 < lat < 44.9 and 20.4 < lon < 20.5 and h == pytest.approx(117.0, abs=0.01)
    withheld = [f for f in points if f.properties["status"] == "withheld"]
    assert len(withheld) == WITHHELD and all(_within(f.properties["t"], f.properties["t"], WINDOWS)
                                             for f in withheld)  # fmt: skip


def test_kml_parses_and_has_the_structure(run_dir):
    path = _export(run_dir, "kml")
    text = path.read_text()
    root = ET.fromstring(text.encode())
    assert root.tag == f"{KML}kml"
    doc = root.find(f"{KML}Document")
    assert doc is not None
    styles = {s.get("id") for s in doc.findall(f"{KML}Style")}
    placemarks = doc.findall(f".//{KML}Placemark")
    for pm in placemarks:
        assert pm.findtext(f"{KML}styleUrl")[1:] in styles
    lines = doc.findall(f".//{KML}LineString")
    assert len(lines) == 7
    for ls in lines:
        coords = [c.split(",") for c in ls.findtext(f"{KML}coordinates").split()]
        assert len(coords) >= 2 and all(len(c) == 2 for c in coords)
        assert all(-180 <= float(c[0]) <= 180 and -90 <= float(c[1]) <= 90 for c in coords)
    assert len(doc.findall(f".//{KML}Point")) == 181
    k = fastkml.KML.from_string(text.encode())  # the library reads it too
    feats = list(k.features)
    assert len(feats) == 1 and len(list(feats[0].features)) >= 2


def test_gpx_parses_with_gpxpy(run_dir):
    path = _export(run_dir, "gpx", "--spacing-m", "0")
    gpx = gpxpy.parse(path.read_text())
    kinds = [t.type for t in gpx.tracks]
    assert kinds == ["navigation", "outage", "pred"]
    assert [len(t.segments) for t in gpx.tracks] == [4, 2, 1]
    n = sum(len(s.points) for t in gpx.tracks for s in t.segments)
    assert n == 1700 + 7
    assert len(gpx.waypoints) == 181
    assert sum(w.type == "withheld" for w in gpx.waypoints) == WITHHELD
    p = gpx.tracks[0].segments[0].points[0]
    assert p.elevation == pytest.approx(117.0, abs=0.01)


def test_smoothed_needs_the_smoothed_trajectory(run_dir, tmp_path, capsys):
    assert main(["export", str(run_dir), "--format", "gpx", "--smoothed"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"{run_dir / 'trajectory_smoothed.csv'}: not found; --smoothed needs a run with a "
                   "smoother (pipeline.smoother: {name: rts})"]  # fmt: skip
    with pytest.raises(InputError, match="trajectory.csv: not found"):
        collect(tmp_path, smoothed=True)
    # with it, the smoothed positions are exported (here: shifted 10 m north)
    lines = (run_dir / "trajectory.csv").read_text().splitlines()
    out = [lines[0]]
    for ln in lines[1:]:
        c = ln.split(",")
        c[1] = f"{float(c[1]) + 10.0 / 111_000:.9f}"
        out.append(",".join(c))
    (run_dir / "trajectory_smoothed.csv").write_text("\n".join(out) + "\n")
    try:
        assert main(["export", str(run_dir), "--format", "geojson", "--smoothed"]) == 0
        sm = json.loads((run_dir / "trajectory_smoothed.geojson").read_text())
        fw = json.loads(_export(run_dir, "geojson").read_text())
        lat_s, lat_f = (doc["features"][0]["geometry"]["coordinates"][0][1] for doc in (sm, fw))
        assert lat_s - lat_f == pytest.approx(10.0 / 111_000, rel=1e-3)
    finally:
        (run_dir / "trajectory_smoothed.csv").unlink()


def test_bad_format_is_a_usage_error(run_dir, capsys):
    assert main(["export", str(run_dir), "--format", "shp"]) == 2
    assert "invalid choice: 'shp'" in capsys.readouterr().err
