"""``format: rosbag``: ROS 1 and ROS 2 (sqlite3, mcap) bags written with rosbags' own writer.

Truths used: a simulated drive written to bags in FLU/ENU must give the same trajectory as the
native CSV files it came from (the frame conversions are exact sign flips and axis swaps), and so
must the drive_0708 excerpt; the fast numpy decoding equals rosbags' deserialisation of every
message; gravity and a left turn have known signs in FRD; broken bags stop with one golden line.

Run ``python tests/readers/test_readers_rosbag.py --bench [--minutes 60] [--repeat 3]`` for the read
rate of a simulated 1 h drive (100 Hz IMU, 1 Hz NavSatFix + velocity, 10 Hz odometry) in each bag
storage.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

rosbags = pytest.importorskip(
    "rosbags", reason="format: rosbag needs the 'ros' extra (pip install 'fusionkit[ros]')"
)

from fusionkit_builtins.readers.rosbag import RosbagParams, RosbagReader, decode  # noqa: E402
from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from fusionkit.errors import InputError  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
STORAGES = ("ros1", "sqlite3", "mcap")

IMU = "sensor_msgs/msg/Imu"
NAVSAT = "sensor_msgs/msg/NavSatFix"
TWIST = "geometry_msgs/msg/TwistStamped"
TWIST_COV = "geometry_msgs/msg/TwistWithCovarianceStamped"
ODOM = "nav_msgs/msg/Odometry"
MAG = "sensor_msgs/msg/MagneticField"


# ---- writing bags (the inverse of the reader: FRD -> FLU, NED -> ENU) -----------------------------
class Msgs:
    """Message objects of one typestore (ROS 1 headers have a seq, ROS 2 ones do not)."""

    def __init__(self, storage: str):
        self.ros1 = storage == "ros1"
        self.ts = get_typestore(Stores.ROS1_NOETIC if self.ros1 else Stores.ROS2_HUMBLE)
        self.T = self.ts.types

    def header(self, ns: int, frame: str) -> Any:
        st = self.T["builtin_interfaces/msg/Time"](sec=int(ns // 10**9), nanosec=int(ns % 10**9))
        H = self.T["std_msgs/msg/Header"]
        return H(seq=0, stamp=st, frame_id=frame) if self.ros1 else H(stamp=st, frame_id=frame)

    def v3(self, v: Any) -> Any:
        return self.T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def imu(self, ns: int, gyro: Any, acc: Any, frame: str = "imu_link") -> Any:
        z9 = np.zeros(9)
        q = self.T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
        return self.T[IMU](self.header(ns, frame), q, z9, self.v3(gyro), z9, self.v3(acc), z9)

    def navsat(self, ns: int, lla: Any, var_enu: Any = None, status: int = 2, frame: str = "gps") -> Any:
        cov = np.zeros(9)
        ctype = 0
        if var_enu is not None and np.all(np.isfinite(var_enu)):
            cov[[0, 4, 8]] = var_enu
            ctype = 2
        st = self.T["sensor_msgs/msg/NavSatStatus"](status=status, service=1)
        return self.T[NAVSAT](
            self.header(ns, frame), st, float(lla[0]), float(lla[1]), float(lla[2]), cov, ctype
        )

    def twist(self, ns: int, v: Any, frame: str = "base_link") -> Any:
        tw = self.T["geometry_msgs/msg/Twist"](linear=self.v3(v), angular=self.v3((0, 0, 0)))
        return self.T[TWIST](self.header(ns, frame), tw)

    def twist_cov(self, ns: int, v: Any, var_enu: Any = None, frame: str = "enu") -> Any:
        tw = self.T["geometry_msgs/msg/Twist"](linear=self.v3(v), angular=self.v3((0, 0, 0)))
        cov = np.zeros(36)
        if var_enu is not None and np.all(np.isfinite(var_enu)):
            cov[[0, 7, 14]] = var_enu
        twc = self.T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=cov)
        return self.T[TWIST_COV](self.header(ns, frame), twc)

    def odom(self, ns: int, speed: float, frame: str = "odom", child: str = "base_link") -> Any:
        T = self.T
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        )
        tw = T["geometry_msgs/msg/Twist"](linear=self.v3((speed, 0, 0)), angular=self.v3((0, 0, 0)))
        return T[ODOM](
            self.header(ns, frame),
            child,
            T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=np.zeros(36)),
        )

    def mag(self, ns: int, field_t: Any, frame: str = "mag") -> Any:
        return self.T[MAG](self.header(ns, frame), self.v3(field_t), np.zeros(9))

    def raw(self, msg: Any, msgtype: str) -> bytes:
        return bytes(
            self.ts.serialize_ros1(msg, msgtype) if self.ros1 else self.ts.serialize_cdr(msg, msgtype)
        )


def write_bag(
    path: Path, storage: str, topics: dict[str, tuple[str, list[tuple[int, Any]]]], recv_offset_ns: int = 0
) -> Path:
    """Write ``{topic: (msgtype, [(stamp_ns, message object or raw bytes)])}``; returns the bag path
    (the .bag file, or the ROS 2 bag directory). Receive time = stamp + ``recv_offset_ns``."""
    m = Msgs(storage)
    rows = []
    for topic, (msgtype, msgs) in topics.items():
        for ns, msg in msgs:
            rows.append((ns + recv_offset_ns, topic, msg if isinstance(msg, bytes) else m.raw(msg, msgtype)))
    rows.sort(key=lambda r: r[0])
    if storage == "ros1":
        bag = path.with_suffix(".bag")
        with Writer1(bag) as w:
            conns = {t: w.add_connection(t, mt, typestore=m.ts) for t, (mt, _) in topics.items()}
            for ts, topic, raw in rows:
                w.write(conns[topic], ts, raw)
        return bag
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    with Writer2(path, version=9, storage_plugin=plugin) as w:
        conns = {t: w.add_connection(t, mt, typestore=m.ts) for t, (mt, _) in topics.items()}
        for ts, topic, raw in rows:
            w.write(conns[topic], ts, raw)
    return path


def stamp_ns(t: np.ndarray) -> np.ndarray:
    """Seconds -> integer nanoseconds (sec * 1e9 + nanosec), the inverse of the reader's."""
    sec = np.floor(t)
    return sec.astype(np.int64) * 10**9 + np.round((t - sec) * 1e9).astype(np.int64)


def _csv(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def drive_topics(drive: Path, storage: str) -> dict[str, tuple[str, list[tuple[int, Any]]]]:
    """A native simulated drive (imu.csv, gps.csv, odo.csv, mag.csv) as ROS messages in FLU/ENU."""
    m = Msgs(storage)
    flu = np.array([1.0, -1.0, -1.0])
    imu = _csv(drive / "imu.csv")
    gps = _csv(drive / "gps.csv")
    gps_head = (drive / "gps.csv").read_text().split("\n", 1)[0].split(",")
    odo = _csv(drive / "odo.csv")
    mag = _csv(drive / "mag.csv")
    ns = {k: stamp_ns(a[:, 0]) for k, a in (("imu", imu), ("gps", gps), ("odo", odo), ("mag", mag))}
    pos_var = vel_var = None
    if "pos_std_n_m" in gps_head:
        c = {n: gps[:, i] for i, n in enumerate(gps_head)}
        pos_var = np.column_stack([c["pos_std_e_m"], c["pos_std_n_m"], c["pos_std_d_m"]]) ** 2
        vel_var = np.repeat(c["vel_std_mps"][:, None] ** 2, 3, axis=1)
    return {
        "/imu/data": (
            IMU,
            [(int(n), m.imu(int(n), r[1:4] * flu, r[4:7] * flu)) for n, r in zip(ns["imu"], imu)],
        ),
        "/fix": (
            NAVSAT,
            [
                (int(n), m.navsat(int(n), r[1:4], None if pos_var is None else pos_var[i]))
                for i, (n, r) in enumerate(zip(ns["gps"], gps))
            ],
        ),
        "/fix_velocity": (
            TWIST_COV,
            [
                (int(n), m.twist_cov(int(n), (r[5], r[4], -r[6]), None if vel_var is None else vel_var[i]))
                for i, (n, r) in enumerate(zip(ns["gps"], gps))
            ],
        ),
        "/odom": (ODOM, [(int(n), m.odom(int(n), r[1])) for n, r in zip(ns["odo"], odo)]),
        "/imu/mag": (MAG, [(int(n), m.mag(int(n), r[1:4] * 1e-6 * flu)) for n, r in zip(ns["mag"], mag)]),
    }


BAG_INPUTS = (
    "  simulate: null\n"
    "  imu: {{path: {bag}, format: rosbag, topic: /imu/data, instantaneous: false}}\n"
    "  gps: {{path: {bag}, format: rosbag, topic: /fix, velocity_topic: /fix_velocity}}\n"
    "  odometer: {{path: {bag}, format: rosbag, topic: /odom}}\n"
    "  magnetometer: {{path: {bag}, format: rosbag, topic: /imu/mag, declination_deg: 4.5}}\n"
)
CSV_INPUTS = (
    "  simulate: null\n"
    "  imu: {{path: {d}/imu.csv}}\n"
    "  gps: {{path: {d}/gps.csv}}\n"
    "  odometer: {{path: {d}/odo.csv}}\n"
    "  magnetometer: {{path: {d}/mag.csv, declination_deg: 4.5}}\n"
)
RUN_TAIL = "outages: [[205, 220]]\noutput: {rate_hz: 10}\n"


def _config(path: Path, inputs: str) -> Path:
    path.write_text(f"extends: {ROOT / 'configs' / 'paper_adaptive.yaml'}\ninputs:\n{inputs}{RUN_TAIL}")
    return path


def _trajectory(out: Path) -> tuple[np.ndarray, list[str]]:
    lines = (out / "trajectory.csv").read_text().splitlines()[1:]
    num = np.array([[float(x) for x in ln.split(",")[:-1]] for ln in lines])
    return num, [ln.rsplit(",", 1)[1] for ln in lines]


# ---- fixtures --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sim_drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """240 s of the paper drive (180 s alignment, then 60 s of driving) as native CSV files."""
    from fusionkit.sim.simulate import simulate_from_config, write_drive

    d = tmp_path_factory.mktemp("rosdrive") / "drive"
    sim = simulate_from_config(ROOT / "configs" / "scenarios" / "paper_drive.yaml", None, 1, duration_s=240.0)
    write_drive(sim, d)
    return d


@pytest.fixture(scope="module")
def drive_bag(sim_drive: Path) -> Any:
    """The simulated drive as a bag of each storage, written once: ``drive_bag(storage)``."""
    cache: dict[str, Path] = {}

    def get(storage: str) -> Path:
        if storage not in cache:
            cache[storage] = write_bag(
                sim_drive.parent / f"bag_{storage}", storage, drive_topics(sim_drive, storage)
            )
        return cache[storage]

    return get


@pytest.fixture(scope="module")
def csv_run(sim_drive: Path) -> Path:
    from fusionkit.engine.run import run_config

    cfg = _config(sim_drive.parent / "csv.yaml", CSV_INPUTS.format(d=sim_drive))
    out = sim_drive.parent / "csv_run"
    run_config(cfg, out_dir=out)
    return out


# ---- round trips ----------------------------------------------------------------------------------
@pytest.mark.parametrize("storage", STORAGES)
def test_simulated_drive_round_trip_gives_the_csv_trajectory(
    storage: str, sim_drive: Path, csv_run: Path, drive_bag: Any
) -> None:
    from fusionkit.engine.run import run_config

    base = sim_drive.parent
    bag = drive_bag(storage)
    cfg = _config(base / f"bag_{storage}.yaml", BAG_INPUTS.format(bag=bag))
    out = base / f"bag_{storage}_run"
    report = run_config(cfg, out_dir=out)
    a, mode_a = _trajectory(csv_run)
    b, mode_b = _trajectory(out)
    assert a.shape == b.shape and a.shape[0] > 2000
    assert mode_a == mode_b and "PRED" in mode_b  # the outage [205, 220] was bridged alike
    assert np.max(np.abs(a - b)) <= 1e-9
    assert report["counts"]["imu_samples"] == 24000
    csv_report = json.loads((csv_run / "report.json").read_text())
    assert report["counts"] == csv_report["counts"]  # the same epochs used, withheld, rejected
    assert report["n_rejections"] == csv_report["n_rejections"]


def test_streams_equal_the_native_reader_output(sim_drive: Path, drive_bag: Any) -> None:
    """Stream by stream (before the pipeline): FLU/ENU -> FRD/NED and T -> uT undo the writer."""
    from fusionkit_builtins.readers import CsvParams, FusionkitCsvReader

    bag = drive_bag("mcap")
    native = FusionkitCsvReader(CsvParams())
    cases = {
        "imu": ("imu.csv", {"topic": "/imu/data", "instantaneous": False}),
        "gps": ("gps.csv", {"topic": "/fix", "velocity_topic": "/fix_velocity"}),
        "odometer": ("odo.csv", {"topic": "/odom"}),
        "magnetometer": ("mag.csv", {"topic": "/imu/mag"}),
    }
    for stream, (name, opts) in cases.items():
        want = native.read(sim_drive / name, stream)
        got = RosbagReader(RosbagParams(**opts)).read(bag, stream)
        assert np.max(np.abs(got.t - want.t)) == 0.0, stream
        for key in ("gyro_radps", "acc_mps2", "lat_rad", "lon_rad", "h_m", "vel_n_mps", "speed_mps"):
            if key in want.columns:
                np.testing.assert_array_equal(got.columns[key], want.columns[key], err_msg=f"{stream} {key}")
        if stream == "magnetometer":
            np.testing.assert_allclose(got.columns["mag_uT"], want.columns["mag_uT"], rtol=1e-15, atol=1e-12)
    gps = RosbagReader(RosbagParams(topic="/fix", velocity_topic="/fix_velocity")).read(bag, "gps")
    assert gps.meta["velocity_matched"] == len(gps) and gps.meta["velocity_max_offset_s"] == 0.0
    assert (gps.columns["quality"] == 4.0).all()  # GBAS_FIX -> RTKLIB Q 4
    assert np.isnan(gps.columns["sats"]).all() and np.isnan(gps.columns["pdop"]).all()


ROUTES = {
    "ros1": "ros1 chunk + index records",
    "sqlite3": "sqlite3 bulk query",
    "mcap": "mcap chunk + message index",
}


@pytest.mark.parametrize("storage", STORAGES)
def test_bulk_raw_reads_equal_rosbags_messages(
    storage: str, drive_bag: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The bulk route of each storage gives exactly what rosbags' messages() gives."""
    from fusionkit_builtins.readers import rosbag as rb

    bag = drive_bag(storage)
    opts = {"imu": {"topic": "/imu/data"}, "gps": {"topic": "/fix", "velocity_topic": "/fix_velocity"}}
    fast = {k: RosbagReader(RosbagParams(**o)).read(bag, k) for k, o in opts.items()}
    monkeypatch.setattr(rb._Bag, "_fast_source", lambda self, conns: None)
    monkeypatch.setattr(rb, "_Ros1Index", None)  # ROS 1: rosbags opens the bag too
    slow = {k: RosbagReader(RosbagParams(**o)).read(bag, k) for k, o in opts.items()}
    for k in opts:
        assert (
            fast[k].meta["raw_read"] == ROUTES[storage] and slow[k].meta["raw_read"] == "rosbags messages()"
        )
        np.testing.assert_array_equal(fast[k].t, slow[k].t)
        for c in fast[k].columns:
            np.testing.assert_array_equal(fast[k].columns[c], slow[k].columns[c])


@pytest.mark.parametrize("storage", STORAGES)
def test_a_bag_is_opened_once_for_the_streams_of_a_run(
    storage: str, drive_bag: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The streams of one run share one opening of the bag; a changed file is opened again."""
    from fusionkit_builtins.readers import rosbag as rb

    bag = drive_bag(storage)
    opened: list[Any] = []
    real = rb._cached

    def counting(opener: Any, path: Path) -> Any:
        n = len(rb._OPENED)
        got = real(opener, path)
        if len(rb._OPENED) > n or got not in opened:
            opened.append(got)
        return got

    monkeypatch.setattr(rb, "_cached", counting)
    rb.release()
    imu = RosbagReader(RosbagParams(topic="/imu/data", instantaneous=False)).read(bag, "imu")
    gps = RosbagReader(RosbagParams(topic="/fix", velocity_topic="/fix_velocity")).read(bag, "gps")
    odo = RosbagReader(RosbagParams(topic="/odom")).read(bag, "odometer")
    assert len(opened) == 1 and len(imu) > 0 and len(gps) > 0 and len(odo) > 0
    again = RosbagReader(RosbagParams(topic="/odom")).read(bag, "odometer")  # sqlite3: a second scan
    np.testing.assert_array_equal(again.columns["speed_mps"], odo.columns["speed_mps"])
    f = bag if storage == "ros1" else next(p for p in bag.iterdir() if p.suffix in (".db3", ".mcap"))
    st = f.stat()
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns + 1))
    RosbagReader(RosbagParams(topic="/odom")).read(bag, "odometer")
    assert len(opened) == 2
    rb.release()


def test_drive_0708_excerpt_as_a_bag_gives_the_same_trajectory(tmp_path: Path) -> None:
    """The real excerpt (RTKLIB IMU CSV + .pos) written to a ROS 2 bag runs to the same trajectory."""
    from fusionkit_builtins.readers import RtklibImuParams, RtklibImuReader, RtklibPosParams, RtklibPosReader

    from fusionkit.engine.run import run_config

    data = ROOT / "tests" / "real" / "data"
    imu = RtklibImuReader(RtklibImuParams(tag_method="fit")).read(data / "imu_1934_0_135s.csv", "imu")
    gps = RtklibPosReader(RtklibPosParams()).read(data / "gnss_1934_sf_0_135s.pos", "gps")
    m = Msgs("sqlite3")
    flu = np.array([1.0, -1.0, -1.0])
    ti, tg = stamp_ns(imu.t), stamp_ns(gps.t)
    assert np.array_equal(ti // 10**9 + (ti % 10**9) / 1e9, imu.t)  # GPST stamps survive as sec + ns
    std = gps.columns["pos_std_m"]
    var_enu = np.column_stack([std[:, 1], std[:, 0], std[:, 2]]) ** 2
    lla = np.column_stack(
        [np.degrees(gps.columns["lat_rad"]), np.degrees(gps.columns["lon_rad"]), gps.columns["h_m"]]
    )
    v = gps.columns["vel_n_mps"]
    topics = {
        "/imu": (
            IMU,
            [
                (int(n), m.imu(int(n), g * flu, a * flu))
                for n, g, a in zip(ti, imu.columns["gyro_radps"], imu.columns["acc_mps2"])
            ],
        ),
        "/fix": (NAVSAT, [(int(n), m.navsat(int(n), lla[i], var_enu[i])) for i, n in enumerate(tg)]),
        "/vel": (TWIST, [(int(n), m.twist(int(n), (v[i, 1], v[i, 0], -v[i, 2]))) for i, n in enumerate(tg)]),
    }
    bag = write_bag(tmp_path / "drive_0708", "sqlite3", topics)
    # drive_0708.yaml's setup with the bag as inputs (extends would merge the RTKLIB reader options in)
    doc = yaml.safe_load((ROOT / "configs" / "real" / "drive_0708.yaml").read_text())
    imu_in, gps_in = doc["inputs"]["imu"], doc["inputs"]["gps"]
    doc["inputs"] = {
        "imu": {
            "path": str(bag),
            "format": "rosbag",
            "topic": "/imu",
            "instantaneous": False,
            "mounting_rpy_deg": imu_in["mounting_rpy_deg"],
            "time_offset_s": imu_in["time_offset_s"],
        },
        "gps": {
            "path": str(bag),
            "format": "rosbag",
            "topic": "/fix",
            "velocity_topic": "/vel",
            "lever_arm_m": gps_in["lever_arm_m"],
        },
    }
    cfg = tmp_path / "bag.yaml"
    cfg.write_text(yaml.safe_dump(doc))
    run_config(cfg, out_dir=tmp_path / "bag_run")
    run_config(ROOT / "configs" / "real" / "drive_0708_ci.yaml", out_dir=tmp_path / "pos_run")
    a, mode_a = _trajectory(tmp_path / "pos_run")
    b, mode_b = _trajectory(tmp_path / "bag_run")
    assert a.shape == b.shape and a.shape[0] > 1000
    assert mode_a == mode_b
    assert np.max(np.abs(a - b)) <= 1e-9


# ---- decoding and frames ----------------------------------------------------------------------------
@pytest.mark.parametrize("storage", STORAGES)
def test_fast_decoding_equals_rosbags_deserialisation(storage: str, tmp_path: Path) -> None:
    """Every message of every type, with frame ids of several lengths (CDR alignment changes)."""
    from rosbags.highlevel import AnyReader

    m = Msgs(storage)
    rng = np.random.default_rng(3)
    frames = ["", "a", "imu", "imu_link", "base_link_long_name"]
    topics: dict[str, tuple[str, list[tuple[int, Any]]]] = {
        "/imu": (IMU, []),
        "/fix": (NAVSAT, []),
        "/v": (TWIST_COV, []),
        "/t": (TWIST, []),
        "/o": (ODOM, []),
        "/m": (MAG, []),
    }
    for i in range(40):
        ns = 10**9 + i * 10**7 + int(rng.integers(0, 10**6))
        f = frames[i % len(frames)]
        x = rng.normal(size=3)
        topics["/imu"][1].append((ns, m.imu(ns, x, x[::-1], frame=f)))
        topics["/fix"][1].append((ns, m.navsat(ns, x * 10, np.abs(x), status=int(i % 3), frame=f)))
        topics["/v"][1].append((ns, m.twist_cov(ns, x, np.abs(x), frame=f)))
        topics["/t"][1].append((ns, m.twist(ns, x, frame=f)))
        topics["/o"][1].append((ns, m.odom(ns, float(x[0]), frame=f, child=frames[(i * 3) % len(frames)])))
        topics["/m"][1].append((ns, m.mag(ns, x * 1e-5, frame=f)))
    bag = write_bag(tmp_path / "dec", storage, topics)
    with AnyReader([bag]) as r:
        for topic, (msgtype, _) in topics.items():
            conns = [c for c in r.connections if c.topic == topic]
            raws = [raw for _, _, raw in r.messages(connections=conns)]
            f = decode(raws, msgtype, storage != "ros1")
            for k, raw in enumerate(raws):
                msg = r.deserialize(raw, msgtype)
                st = msg.header.stamp
                assert f["stamp_ns"][k] == st.sec * 10**9 + st.nanosec
                if msgtype == IMU:
                    assert list(f["gyro"][k]) == [
                        msg.angular_velocity.x,
                        msg.angular_velocity.y,
                        msg.angular_velocity.z,
                    ]
                    want = [msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z]
                    assert list(f["acc"][k]) == want
                elif msgtype == NAVSAT:
                    assert list(f["lla"][k]) == [msg.latitude, msg.longitude, msg.altitude]
                    assert list(f["cov"][k]) == list(msg.position_covariance)
                    assert (
                        f["status"][k] == msg.status.status
                        and f["cov_type"][k] == msg.position_covariance_type
                    )
                elif msgtype == TWIST_COV:
                    tw = msg.twist.twist.linear
                    assert list(f["linear"][k]) == [tw.x, tw.y, tw.z]
                    assert list(f["cov"][k]) == list(msg.twist.covariance)
                elif msgtype in (TWIST, ODOM):
                    tw = (msg.twist if msgtype == TWIST else msg.twist.twist).linear
                    assert list(f["linear"][k]) == [tw.x, tw.y, tw.z]
                else:
                    assert list(f["field"][k]) == [
                        msg.magnetic_field.x,
                        msg.magnetic_field.y,
                        msg.magnetic_field.z,
                    ]


def test_flu_enu_conventions_and_mounting_after_them(tmp_path: Path) -> None:
    """docs/ros.md's worked example: a car at rest turning left, IMU yawed 90 deg left on it."""
    from fusionkit.config.loader import load_config
    from fusionkit.engine.assembly import assemble
    from fusionkit.engine.inputs import load_inputs
    from fusionkit.plugin import StreamData

    g = 9.80665
    m = Msgs("mcap")
    ns = [int(1.7e18) + k * 10**7 for k in range(200)]
    # ROS IMU (FLU) whose x axis points to the vehicle's left: the vehicle's forward is the
    # sensor's -y. Gravity reaction is +z (up); a left turn (CCW seen from above) is +z rate;
    # a forward acceleration of 1 m/s^2 reads -1 on the sensor's y.
    imu = [(n, m.imu(n, (0.0, 0.0, 0.1), (0.0, -1.0, g))) for n in ns]
    fix = [(ns[0], m.navsat(ns[0], (44.8, 20.4, 117.0), (4.0, 1.0, 9.0)))]
    vel = [(ns[0], m.twist(ns[0], (3.0, 4.0, 0.5)))]  # ENU: 3 m/s east, 4 north, 0.5 up
    bag = write_bag(
        tmp_path / "frames", "mcap", {"/imu": (IMU, imu), "/fix": (NAVSAT, fix), "/vel": (TWIST, vel)}
    )
    raw = RosbagReader(RosbagParams(topic="/imu")).read(bag, "imu")
    np.testing.assert_allclose(raw.columns["acc_mps2"][-1], [0.0, 1.0, -g])  # FRD, sensor axes
    np.testing.assert_allclose(raw.columns["gyro_radps"][-1], [0.0, 0.0, -0.1])
    gps = RosbagReader(RosbagParams(topic="/fix", velocity_topic="/vel")).read(bag, "gps")
    np.testing.assert_allclose(gps.columns["vel_n_mps"][0], [4.0, 3.0, -0.5])
    np.testing.assert_allclose(gps.columns["pos_std_m"][0], [1.0, 2.0, 3.0])  # N, E, D from ENU 4, 1, 9
    cfg = tmp_path / "frames.yaml"
    cfg.write_text(
        f"extends: {ROOT / 'configs' / 'paper_adaptive.yaml'}\n"
        "inputs:\n  simulate: null\n"
        # FRD sensor x = vehicle left = FRD -y: the sensor is yawed -90 deg from the vehicle
        f"  imu: {{path: {bag}, format: rosbag, topic: /imu, mounting_rpy_deg: [0, 0, -90]}}\n"
        f"  gps: {{path: {bag}, format: rosbag, topic: /fix}}\n"
        "pipeline:\n  aiding: {odometer: null, magnetometer: null}\n"
    )
    loaded = load_config(cfg)
    inputs = load_inputs(assemble(loaded.model, loaded.registry, loaded.doc.base_dir))
    body = StreamData.concat(list(inputs.imu_blocks))
    np.testing.assert_allclose(body.columns["acc_mps2"][-1], [1.0, 0.0, -g], atol=1e-12)  # 1 m/s^2 forward
    np.testing.assert_allclose(
        body.columns["gyro_radps"][-1], [0.0, 0.0, -0.1], atol=1e-12
    )  # left turn: -z in FRD


def test_instantaneous_samples_become_interval_averages_and_receive_time(tmp_path: Path) -> None:
    m = Msgs("ros1")
    ns = [10**9 + k * 10**7 for k in range(100)]
    imu = [(n, m.imu(n, (0.0, 0.0, 0.01 * k), (0.0, 0.0, 9.81))) for k, n in enumerate(ns)]
    bag = write_bag(tmp_path / "inst", "ros1", {"/imu": (IMU, imu)}, recv_offset_ns=3 * 10**6)
    inst = RosbagReader(RosbagParams(topic="/imu")).read(bag, "imu")
    assert inst.meta["imu_samples"] == "instantaneous -> interval averages (trapezoid)"
    # FLU z rate 0.01 k -> FRD -0.01 k; the trapezoid over (k-1, k] is -0.01 (k - 0.5)
    np.testing.assert_allclose(
        inst.columns["gyro_radps"][1:, 2], -0.01 * (np.arange(1, 100) - 0.5), atol=1e-15
    )
    avg = RosbagReader(RosbagParams(topic="/imu", instantaneous=False)).read(bag, "imu")
    np.testing.assert_allclose(avg.columns["gyro_radps"][:, 2], -0.01 * np.arange(100), atol=1e-15)
    recv = RosbagReader(RosbagParams(topic="/imu", time="receive")).read(bag, "imu")
    np.testing.assert_allclose(recv.t - inst.t, 0.003, atol=1e-9)
    assert inst.t[0] == 1.0 and inst.t[-1] == 1.99


def test_velocity_matching_nearest_within_tolerance_is_counted(tmp_path: Path) -> None:
    m = Msgs("sqlite3")
    fixes = [(k * 10**9, m.navsat(k * 10**9, (44.8, 20.4, 100.0), status=0 if k else -1)) for k in range(10)]
    # velocity 2 ms after the fix for k < 5, 50 ms after for k >= 5 (beyond the 5 ms tolerance)
    vel = [
        (k * 10**9 + (2 if k < 5 else 50) * 10**6, m.twist(k * 10**9, (float(k), 0.0, 0.0)))
        for k in range(10)
    ]
    bag = write_bag(tmp_path / "vm", "sqlite3", {"/fix": (NAVSAT, fixes), "/vel": (TWIST, vel)})
    gps = RosbagReader(RosbagParams(topic="/fix", velocity_topic="/vel", time="receive")).read(bag, "gps")
    assert gps.counts == {"no_fix": 1, "velocity_unmatched": 5, "velocity_unused": 6, "velocity_inexact": 4}
    np.testing.assert_array_equal(gps.columns["vel_n_mps"][:4, 1], [1.0, 2.0, 3.0, 4.0])  # east
    assert np.isnan(gps.columns["vel_n_mps"][4:]).all()
    assert gps.meta["velocity_max_offset_s"] == pytest.approx(0.002)
    assert (gps.columns["quality"] == 5.0).all()  # STATUS_FIX: single point
    assert np.isnan(gps.columns["pos_std_m"]).all()  # covariance_type unknown


# ---- bad bags: one golden line each ---------------------------------------------------------------
@pytest.fixture()
def small_bag(tmp_path: Path) -> Path:
    m = Msgs("mcap")
    ns = [10**9 + k * 10**7 for k in range(50)]
    topics = {
        "/imu": (IMU, [(n, m.imu(n, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81))) for n in ns]),
        "/fix": (NAVSAT, [(ns[0], m.navsat(ns[0], (44.8, 20.4, 100.0)))]),
        "/empty": (MAG, []),
    }
    return write_bag(tmp_path / "small", "mcap", topics)


def _error(bag: Path, stream: str, **opts: Any) -> str:
    with pytest.raises(InputError) as ei:
        RosbagReader(RosbagParams(**opts)).read(bag, stream)
    msg = str(ei.value)
    assert "\n" not in msg
    return msg


def test_missing_topic_lists_the_topics_of_the_bag(small_bag: Path) -> None:
    assert _error(small_bag, "imu", topic="/imu/data") == (
        f"{small_bag}: inputs.imu.topic: no topic /imu/data in the bag; it has: /empty "
        "(sensor_msgs/msg/MagneticField), /fix (sensor_msgs/msg/NavSatFix), /imu (sensor_msgs/msg/Imu)"
    )


def test_topic_not_given_lists_the_topics(small_bag: Path) -> None:
    assert _error(small_bag, "imu") == (
        f"{small_bag}: inputs.imu.topic: not given, expected one of: /empty "
        "(sensor_msgs/msg/MagneticField), /fix (sensor_msgs/msg/NavSatFix), /imu (sensor_msgs/msg/Imu)"
    )


def test_wrong_message_type_says_what_was_found(small_bag: Path) -> None:
    assert _error(small_bag, "gps", topic="/imu") == (
        f"{small_bag}: topic /imu carries sensor_msgs/msg/Imu, expected sensor_msgs/msg/NavSatFix "
        "for inputs.gps.topic"
    )
    assert _error(small_bag, "gps", topic="/fix", velocity_topic="/imu") == (
        f"{small_bag}: topic /imu carries sensor_msgs/msg/Imu, expected "
        "geometry_msgs/msg/TwistWithCovarianceStamped or geometry_msgs/msg/TwistStamped for "
        "inputs.gps.velocity_topic"
    )


def test_empty_topic(small_bag: Path) -> None:
    assert _error(small_bag, "magnetometer", topic="/empty") == (
        f"{small_bag}: topic /empty has no messages, expected sensor_msgs/msg/MagneticField messages"
    )


def test_stream_the_format_cannot_carry(small_bag: Path) -> None:
    assert _error(small_bag, "reference", topic="/imu") == (
        f"{small_bag}: inputs.reference.format: rosbag cannot read a reference stream, expected one of "
        "imu, gps, odometer, magnetometer"
    )


def test_truncated_message_and_wrong_layout_name_the_message(tmp_path: Path) -> None:
    m = Msgs("sqlite3")
    ns = [10**9 + k * 10**7 for k in range(5)]
    raws = [m.raw(m.imu(n, (0, 0, 0), (0, 0, 9.81)), IMU) for n in ns]
    raws[3] = raws[3][:100]
    bag = write_bag(tmp_path / "cut", "sqlite3", {"/imu": (IMU, list(zip(ns, raws)))})
    assert _error(bag, "imu", topic="/imu") == (
        f"{bag}: topic /imu message 4: 100 bytes, too short for sensor_msgs/msg/Imu "
        "(truncated, or not this message type)"
    )
    # a Twist where an Imu belongs (the connection says Imu): the bytes do not fit
    raws = [m.raw(m.twist(n, (1, 2, 3)), TWIST) for n in ns]
    bag = write_bag(tmp_path / "wrong", "sqlite3", {"/imu": (IMU, list(zip(ns, raws)))})
    assert _error(bag, "imu", topic="/imu") == (
        f"{bag}: topic /imu message 1: 76 bytes, too short for sensor_msgs/msg/Imu "
        "(truncated, or not this message type)"
    )


def test_time_going_back_names_the_message(tmp_path: Path) -> None:
    m = Msgs("ros1")
    ns = [10**9 + k * 10**7 for k in range(6)]
    stamps = list(ns)
    stamps[4] = ns[2]
    imu = [(n, m.raw(m.imu(s, (0, 0, 0), (0, 0, 9.81)), IMU)) for n, s in zip(ns, stamps)]
    bag = write_bag(tmp_path / "back", "ros1", {"/imu": (IMU, imu)})
    assert _error(bag, "imu", topic="/imu") == (
        f"{bag}: topic /imu message 5: header.stamp 1.020000000 s is not after the previous message's, "
        "expected increasing times (time: receive uses the bag's order)"
    )
    assert len(RosbagReader(RosbagParams(topic="/imu", time="receive")).read(bag, "imu")) == 6


@pytest.mark.parametrize("storage", STORAGES)
def test_truncated_bag_is_an_input_error(storage: str, tmp_path: Path) -> None:
    m = Msgs(storage)
    ns = [10**9 + k * 10**7 for k in range(3000)]
    bag = write_bag(
        tmp_path / "trunc", storage, {"/imu": (IMU, [(n, m.imu(n, (0, 0, 0), (0, 0, 9.81))) for n in ns])}
    )
    files = [bag] if storage == "ros1" else [p for p in bag.iterdir() if p.suffix in (".db3", ".mcap")]
    data = files[0].read_bytes()
    files[0].write_bytes(data[: len(data) // 2])
    msg = _error(bag, "imu", topic="/imu")
    assert msg.startswith(f"{bag}: ")
    assert (
        ("cannot open the bag: " in msg) or ("(truncated or corrupt?)" in msg) or ("no topic /imu" in msg)
    ), msg


def test_cli_exit_2_one_line(small_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from fusionkit.cli.main import main

    cfg = tmp_path / "run.yaml"
    cfg.write_text(
        f"extends: {ROOT / 'configs' / 'paper_adaptive.yaml'}\n"
        f"inputs:\n  simulate: null\n  imu: {{path: {small_bag}, format: rosbag, topic: /imu}}\n"
        f"  gps: {{path: {small_bag}, format: rosbag, topic: /nope}}\n"
        "pipeline:\n  aiding: {odometer: null, magnetometer: null}\n"
    )
    rc = main(["run", str(cfg), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "Traceback" not in err[0]
    assert "inputs.gps.topic: no topic /nope in the bag; it has: /empty" in err[0]


# ---- the read-rate benchmark (not a test) ---------------------------------------------------------
def _bench(minutes: float, out: Path, repeat: int) -> None:
    """Write a simulated drive of ``minutes`` to each storage (kept for the next call); time
    reading the imu, gps (+ velocity) and odometer streams, wall clock and CPU time, ``repeat``
    times per storage. Importing rosbags and building its type stores (once per process, for
    the first/last-message cross-check) is timed apart."""
    from fusionkit_builtins.readers import rosbag as rb

    from fusionkit.sim.simulate import write_streaming

    t0, c0 = time.perf_counter(), time.process_time()
    import rosbags.rosbag1  # noqa: F401
    import rosbags.rosbag2  # noqa: F401

    rb._typestore(True), rb._typestore(False)
    print(
        f"once per process: rosbags import + type stores {time.perf_counter() - t0:.2f} s wall, "
        f"{time.process_time() - c0:.2f} s CPU"
    )

    drive = out / "drive"
    scenario = ROOT / "configs" / "scenarios" / "long_1h.yaml"
    if not (drive / "scenario.json").is_file():
        t0 = time.perf_counter()
        write_streaming(scenario, drive, seed=1)
        print(f"simulated {scenario.name} in {time.perf_counter() - t0:.1f} s")
    for storage in STORAGES:
        bag = out / (f"bench_{storage}" + (".bag" if storage == "ros1" else ""))
        if not bag.exists():
            topics = drive_topics(drive, storage)
            stop = int(minutes * 60e9)
            topics = {k: (mt, [r for r in rows if r[0] < stop]) for k, (mt, rows) in topics.items()}
            del topics["/imu/mag"]
            n = sum(len(rows) for _, rows in topics.values())
            t0 = time.perf_counter()
            bag = write_bag(out / f"bench_{storage}", storage, topics)
            print(f"{storage}: wrote {n} messages in {time.perf_counter() - t0:.1f} s")
        for _ in range(repeat):
            rb.release()  # every run opens the bag afresh
            t0, c0 = time.perf_counter(), time.process_time()
            got = 0
            for b in RosbagReader(RosbagParams(topic="/imu/data")).iter_blocks(bag, "imu"):
                got += len(b)
            gps = RosbagReader(RosbagParams(topic="/fix", velocity_topic="/fix_velocity")).read(bag, "gps")
            got += len(gps) * 2
            got += len(RosbagReader(RosbagParams(topic="/odom")).read(bag, "odometer"))
            dt, cpu = time.perf_counter() - t0, time.process_time() - c0
            print(
                f"{storage}: read {got} messages in {dt:.2f} s wall = {got / dt / 1e3:.0f} k messages/s; "
                f"{cpu:.2f} s CPU = {got / cpu / 1e3:.0f} k messages/s of CPU time",
                flush=True,
            )


if __name__ == "__main__":
    if "--bench" in sys.argv:
        mins = float(sys.argv[sys.argv.index("--minutes") + 1]) if "--minutes" in sys.argv else 60.0
        where = sys.argv[sys.argv.index("--out") + 1] if "--out" in sys.argv else tempfile.gettempdir()
        reps = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 3
        _bench(mins, Path(where) / "fusionkit_rosbench", reps)
