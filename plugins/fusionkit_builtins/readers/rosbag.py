"""``rosbag``: ROS 1 ``.bag`` and ROS 2 bags (sqlite3, mcap) through the pure-Python ``rosbags``.

No ROS installation is needed (``pip install 'fusionkit[ros]'``). One topic feeds one stream:

==================================================  ==============  =================================
message type                                        stream          what is taken
==================================================  ==============  =================================
``sensor_msgs/Imu``                                 imu             angular velocity, linear accel.
``sensor_msgs/NavSatFix``                           gps             lat, lon, altitude, covariance,
                                                                    status
``geometry_msgs/TwistWithCovarianceStamped``,       gps             velocity (``velocity_topic``,
``geometry_msgs/TwistStamped``                                      ENU), its covariance
``nav_msgs/Odometry``, ``geometry_msgs/TwistStamped``  odometer     ``twist.linear.x``
``sensor_msgs/MagneticField``                       magnetometer    field [T] -> uT
==================================================  ==============  =================================

Frames: ROS bodies are FLU and ROS worlds ENU (REP-103, REP-105); the reader converts them to
fusionkit's FRD body and NED world, so ``mounting_rpy_deg`` (applied by the pipeline after the
reader) describes the rotation from the *FRD version* of the ROS sensor frame to the vehicle.

Speed: the messages' raw bytes are located in bulk (the ROS 1 chunk index, the mcap message
index -- uncompressed chunks read in place from a memory map --, one ordered sqlite3 query for all
topics; rosbags' ``messages()`` for anything else) and never deserialised one by one, nor copied
into a bytes object each; the fixed-layout fields are decoded with numpy for all messages of one
layout at once (CDR alignment for ROS 2, packed for ROS 1). A bag is opened once for the streams
of a run (``_cached``). The first and last message of each topic are also deserialised by
``rosbags`` and compared with the fast decoding (a mismatch is an error, never a silent result).

See ``docs/ros.md``.
"""

from __future__ import annotations

import atexit
import functools
import os
import struct
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from pydantic import Field

from fusionkit.errors import InputError
from fusionkit.plugin import Params, StreamData
from fusionkit_builtins.readers.common import (
    BaseReader,
    ImuOptions,
    ImuTracker,
    imu_data,
    interval_averages,
    unsupported_stream,
)

__all__ = ["RosbagParams", "RosbagReader", "NAVSAT_STATUS_TO_Q", "MSG_TYPES", "FLU_TO_FRD", "ENU_TO_NED"]

#: FLU -> FRD (x forward stays, y left -> right, z up -> down): a rotation by 180 deg about x.
FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])
#: ENU -> NED (swap the horizontal axes, flip the vertical).
ENU_TO_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_FLU_SIGN = np.diag(FLU_TO_FRD).copy()

#: sensor_msgs/NavSatStatus.status -> RTKLIB Q (the gps stream's ``quality``): FIX (0) is a
#: single-point fix (5), SBAS_FIX (1) SBAS (3), GBAS_FIX (2) ground-based augmentation, i.e. DGPS
#: or RTK, which the message does not tell apart (4, DGPS: the cautious reading). NO_FIX (-1)
#: epochs are dropped and counted (``no_fix``); other codes are kept as 0 (unknown).
NAVSAT_STATUS_TO_Q = {0: 5.0, 1: 3.0, 2: 4.0}

IMU = "sensor_msgs/msg/Imu"
NAVSAT = "sensor_msgs/msg/NavSatFix"
TWIST = "geometry_msgs/msg/TwistStamped"
TWIST_COV = "geometry_msgs/msg/TwistWithCovarianceStamped"
ODOM = "nav_msgs/msg/Odometry"
MAG = "sensor_msgs/msg/MagneticField"

#: The message types each stream (and the gps velocity topic) accepts.
MSG_TYPES: dict[str, tuple[str, ...]] = {
    "imu": (IMU,),
    "gps": (NAVSAT,),
    "velocity": (TWIST_COV, TWIST),
    "odometer": (ODOM, TWIST),
    "magnetometer": (MAG,),
}

# ---- fixed-layout decoding ----------------------------------------------------------------------
# A layout is a sequence of items after the std_msgs/Header:
#   ("f8", name, n) n float64 | ("i1", name) int8 | ("u2", name) uint16 | ("u1", name) uint8
#   ("skip8", n) n float64 not needed | ("str",) a string whose content is not needed
Item = tuple[Any, ...]
_LAYOUTS: dict[str, tuple[Item, ...]] = {
    IMU: (
        ("skip8", 4 + 9),  # orientation, its covariance
        ("f8", "gyro", 3),
        ("f8", "gyro_cov0", 1),
        ("skip8", 8),
        ("f8", "acc", 3),
        ("f8", "acc_cov0", 1),
        ("skip8", 8),
    ),
    NAVSAT: (
        ("i1", "status"),
        ("u2", "service"),
        ("f8", "lla", 3),
        ("f8", "cov", 9),
        ("u1", "cov_type"),
    ),
    TWIST: (("f8", "linear", 3), ("skip8", 3)),
    TWIST_COV: (("f8", "linear", 3), ("skip8", 3), ("f8", "cov", 36)),
    ODOM: (("str",), ("skip8", 3 + 4 + 36), ("f8", "linear", 3), ("skip8", 3 + 36)),
    MAG: (("f8", "field", 3), ("skip8", 9)),
}
_SIZE = {"f8": 8, "skip8": 8, "i1": 1, "u2": 2, "u1": 1}


class _Truncated(Exception):
    def __init__(self, row: int, need: int, have: int):
        super().__init__(row, need, have)
        self.row, self.need, self.have = row, need, have


def _take(buf: np.ndarray, pos: np.ndarray, nbytes: int) -> np.ndarray:
    """The ``nbytes`` bytes at each of the positions ``pos`` of ``buf`` (uint8): a contiguous
    (len(pos), nbytes) uint8 array, gathered in one numpy call (rows of a sliding-window view)."""
    return sliding_window_view(buf, nbytes)[pos]


def _u32(buf: np.ndarray, pos: np.ndarray) -> np.ndarray:
    return _take(buf, pos, 4).view("<u4")[:, 0]


_DT = {"f8": "<f8", "i1": "i1", "u2": "<u2", "u1": "u1"}


def _walk(
    buf: np.ndarray,
    starts: np.ndarray,
    rows: np.ndarray,
    width: int,
    items: Sequence[Item],
    off: int,
    ros2: bool,
    out: dict[str, np.ndarray],
) -> None:
    """Decode ``items`` from offset ``off`` of the messages at ``starts`` of ``buf`` (all ``width``
    bytes long; ``rows`` of the output); a string splits them by its length (the offsets after it
    depend on it). Only the bytes of the wanted fields are gathered (``_extract``)."""

    def aligned(o: int, size: int) -> int:
        if not ros2:
            return o  # ROS 1 is packed
        rel = o - 4  # CDR aligns relative to the end of the 4-byte encapsulation header
        return 4 + (rel + size - 1) // size * size

    fields: list[tuple[str, str, int, int]] = []  # name, dtype, count, offset
    for k, item in enumerate(items):
        kind = item[0]
        if kind == "str":
            o = aligned(off, 4)
            if o + 4 > width:
                raise _Truncated(int(rows[0]), o + 4, width)
            _extract(buf, starts, rows, fields, out)
            lens = _u32(buf, starts + o).astype(np.int64)
            groups = np.unique(lens)
            for s in groups.tolist():
                if groups.size == 1:
                    _walk(buf, starts, rows, width, items[k + 1 :], o + 4 + s, ros2, out)
                else:
                    sel = lens == s
                    _walk(buf, starts[sel], rows[sel], width, items[k + 1 :], o + 4 + s, ros2, out)
            return
        size = _SIZE[kind]
        n = item[1] if kind == "skip8" else (item[2] if kind == "f8" else 1)
        o = aligned(off, size)
        end = o + size * n
        if end > width:
            raise _Truncated(int(rows[0]), end, width)
        if kind != "skip8":
            fields.append((item[1], _DT[kind], n, o))
        off = end
    slack = width - off
    if slack < 0 or slack > (7 if ros2 else 0):
        raise _Truncated(int(rows[0]), off, width)
    _extract(buf, starts, rows, fields, out)


def _extract(
    buf: np.ndarray,
    starts: np.ndarray,
    rows: np.ndarray,
    fields: list[tuple[str, str, int, int]],
    out: dict[str, np.ndarray],
) -> None:
    """Gather the fields (name, dtype, count, offset in the message): neighbouring fields (gaps
    under 16 bytes) in one span, each span read through a structured dtype."""
    spans: list[list[tuple[str, str, int, int]]] = []
    for f in fields:
        if spans and f[3] - _end(spans[-1][-1]) < 16:
            spans[-1].append(f)
        else:
            spans.append([f])
    for span in spans:
        lo, hi = span[0][3], max(_end(f) for f in span)
        dt = np.dtype(
            {
                "names": [f[0] for f in span],
                "formats": [(f[1], (f[2],)) if f[2] > 1 else f[1] for f in span],
                "offsets": [f[3] - lo for f in span],
                "itemsize": hi - lo,
            }
        )
        rec = _take(buf, starts + lo, hi - lo).view(dt)[:, 0]
        for f in span:
            out[f[0]][rows] = rec[f[0]]


def _end(f: tuple[str, str, int, int]) -> int:
    return f[3] + np.dtype(f[1]).itemsize * f[2]


def decode(raws: list[bytes], msgtype: str, ros2: bool) -> dict[str, np.ndarray]:
    """The fields of ``msgtype`` (see ``_LAYOUTS``) of raw messages, plus ``stamp_ns``.

    Raises ``_Truncated`` naming the first message (0-based index into ``raws``) whose bytes do
    not fit the layout, and ``ValueError`` for an encoding other than little-endian CDR.
    """
    return decode_buffer(_Raw.of(raws), msgtype, ros2)


def decode_buffer(raw: _Raw, msgtype: str, ros2: bool) -> dict[str, np.ndarray]:
    """``decode`` of the messages ``raw.buf[raw.starts[i] : raw.starts[i] + raw.lens[i]]``."""
    n = raw.starts.size
    buf, all_starts, all_lens = raw.buf, raw.starts, raw.lens
    items = _LAYOUTS[msgtype]
    out: dict[str, np.ndarray] = {"stamp_ns": np.zeros(n, np.int64)}
    for it in items:
        if it[0] in ("f8",):
            out[it[1]] = np.zeros((n, it[2])) if it[2] > 1 else np.zeros(n)
        elif it[0] in ("i1", "u2", "u1"):
            out[it[1]] = np.zeros(n, {"i1": np.int8, "u2": np.uint16, "u1": np.uint8}[it[0]])
    if n == 0:
        return out
    lengths = np.unique(all_lens)
    for length in lengths.tolist():
        rows = np.arange(n) if lengths.size == 1 else np.flatnonzero(all_lens == length)
        starts = all_starts[rows]
        if ros2:
            if length < 4:
                raise _Truncated(int(rows[0]), 4, length)
            ok = (buf[starts] == 0) & (buf[starts + 1] == 1)
            if not ok.all():
                k = int(np.flatnonzero(~ok)[0])
                enc = bytes(buf[starts[0] : starts[0] + 2]).hex()
                raise ValueError(f"{int(rows[k])}: encapsulation {enc}, expected little-endian CDR 0001")
        so = 4  # ROS 2: encapsulation(4) sec(i4) nanosec(u4); ROS 1: seq(u4) secs(u4) nsecs(u4)
        if length < so + 8:
            raise _Truncated(int(rows[0]), so + 8, length)
        head = _take(buf, starts + so, 8)
        sec = head[:, :4].copy().view("<i4" if ros2 else "<u4")[:, 0]
        nsec = head[:, 4:].copy().view("<u4")[:, 0]
        out["stamp_ns"][rows] = sec.astype(np.int64) * 1_000_000_000 + nsec.astype(np.int64)
        _walk(buf, starts, rows, length, (("str",), *items), so + 8, ros2, out)
    return out


class _Raw(NamedTuple):
    """Raw messages without a bytes object each: message i is ``buf[starts[i]:][:lens[i]]``;
    ``recv`` their receive times [ns]. ``buf`` is a uint8 array (a memory map of an uncompressed
    bag, a decompressed chunk, or the concatenation of fetched blobs)."""

    buf: np.ndarray
    starts: np.ndarray
    lens: np.ndarray
    recv: np.ndarray

    @staticmethod
    def of(raws: Sequence[bytes], recv: np.ndarray | None = None) -> _Raw:
        lens = np.fromiter(map(len, raws), np.int64, len(raws))
        starts = np.zeros(lens.size, np.int64)
        np.cumsum(lens[:-1], out=starts[1:])
        buf = np.frombuffer(b"".join(raws), np.uint8)
        return _Raw(buf, starts, lens, np.zeros(lens.size, np.int64) if recv is None else recv)

    def message(self, i: int) -> bytes:
        s = int(self.starts[i])
        return bytes(self.buf[s : s + int(self.lens[i])])

    def rows(self, sl: slice | np.ndarray) -> _Raw:
        return _Raw(self.buf, self.starts[sl], self.lens[sl], self.recv[sl])

    @staticmethod
    def join(parts: Sequence[_Raw]) -> _Raw:
        """One _Raw of several; their buffers are concatenated unless they are one buffer."""
        if len(parts) == 1:
            return parts[0]
        recv = np.concatenate([p.recv for p in parts])
        lens = np.concatenate([p.lens for p in parts])
        if all(p.buf is parts[0].buf for p in parts):
            return _Raw(parts[0].buf, np.concatenate([p.starts for p in parts]), lens, recv)
        base = np.cumsum([0] + [p.buf.size for p in parts[:-1]])
        starts = np.concatenate([p.starts + b for p, b in zip(parts, base.tolist(), strict=True)])
        return _Raw(np.concatenate([p.buf for p in parts]), starts, lens, recv)


# ---- the reader ---------------------------------------------------------------------------------
class RosbagParams(ImuOptions):
    """Options of ``format: rosbag``."""

    topic: str = Field("", description="the topic of this stream (e.g. /imu/data); required")
    velocity_topic: str | None = Field(
        None,
        description="gps: a TwistWithCovarianceStamped or TwistStamped topic with the GNSS velocity "
        "(ENU world frame), matched to the position epochs by stamp",
    )
    velocity_tolerance_s: float = Field(
        0.005,
        ge=0,
        description="gps: a velocity message is matched to the position epoch with the nearest "
        "stamp when within this much; position epochs without one get no velocity (counted)",
    )
    time: Literal["header", "receive"] = Field(
        "header",
        description="t of a message: its header.stamp (time of validity), or the bag's receive time",
    )
    instantaneous: bool = Field(
        True,
        description="imu: sensor_msgs/Imu samples are instantaneous rates (ROS convention); they "
        "are converted to averages over the interval ending at t (trapezoid). false: the "
        "driver already publishes interval averages",
    )
    position_covariance: Literal["known", "approximated", "ignore"] = Field(
        "known",
        description="gps: use NavSatFix.position_covariance as the per-epoch std when its type is "
        "DIAGONAL_KNOWN or KNOWN ('known'), also APPROXIMATED ('approximated'), or never",
    )


def _stamps_to_s(ns: np.ndarray) -> np.ndarray:
    """Integer nanoseconds -> seconds: the float nearest to the exact value while ns < 2**53
    (one correctly rounded division: a stamp written from a decimal t comes back as that t), else
    seconds + fraction (ROS/Unix epoch times; float64 resolves 0.24 us there)."""
    if ns.size == 0 or (int(np.abs(ns).max()) < 2**53):
        return ns.astype(np.float64) / 1e9
    sec = ns // 1_000_000_000
    return sec.astype(np.float64) + (ns - sec * 1_000_000_000).astype(np.float64) / 1e9


class _Bag:
    """An open bag (rosbags' ROS 1 or ROS 2 ``Reader``, or ``_Ros1Index``) and the errors its
    library raises, as InputError. Messages are deserialised (the cross-check) with rosbags' own
    definitions of the standard types (``_typestore``), built once per process."""

    def __init__(self, path: Path):
        try:
            import rosbags.rosbag1  # noqa: F401 - the library's readers (the fallback, the cross-check)
            import rosbags.rosbag2  # noqa: F401
        except ImportError:  # pragma: no cover - the extra is not installed
            raise InputError(
                f"{path}: format: rosbag needs the rosbags library: pip install 'fusionkit[ros]'"
            ) from None
        self.label = str(path)
        bag = path
        if path.is_file() and path.suffix in (".db3", ".mcap") and (path.parent / "metadata.yaml").is_file():
            bag = path.parent  # a ROS 2 bag's storage file: open its directory
        elif not path.exists():
            raise InputError(f"{path}: no such bag, expected a ROS 1 .bag file or a ROS 2 bag directory")
        elif path.is_dir() and not (path / "metadata.yaml").is_file():
            raise InputError(f"{path}: no metadata.yaml, expected a ROS 2 bag directory (or a ROS 1 .bag)")
        elif path.is_file() and path.suffix != ".bag":
            raise InputError(
                f"{path}: not a bag, expected a ROS 1 .bag file, a ROS 2 bag directory or its "
                ".db3/.mcap file beside metadata.yaml"
            )
        self.ros2 = bag.is_dir() or bag.suffix != ".bag"
        self.bag = bag
        self.route = ""
        self.ros1: _Ros1Index | None = None
        self.sqlite: _Sqlite | None = None
        self.reader: Any = None
        if not self.ros2:
            try:  # rosbags' ROS 1 reader builds a Python object per message when it opens
                self.ros1 = _cached(_Ros1Index, bag)
                self.connections: list[Any] = self.ros1.connections
                return
            except Exception:  # noqa: BLE001,S110 - anything unusual: rosbags reads it (or says why not)
                self.ros1 = None
        else:
            try:  # rosbags' ROS 2 reader counts the messages of every topic (a table scan) on open
                sq: _Sqlite = _cached(_Sqlite, bag)
                self.sqlite = sq
                self.connections = sq.connections
                return
            except Exception:  # noqa: BLE001,S110 - not a plain sqlite3 bag: rosbags reads it
                self.sqlite = None
        self.connections = list(self._rosbags().connections)

    def _rosbags(self) -> Any:
        """rosbags' reader of the bag (opened once per bag and change, see ``_cached``)."""
        if self.reader is None:
            try:
                self.reader = _cached(_open_rosbags, self.bag)
            except Exception as err:  # noqa: BLE001 - rosbags raises many types for a broken bag
                raise InputError(f"{self.label}: cannot open the bag: {_why(err)}") from None
        return self.reader

    def close(self) -> None:
        """Nothing to do: the opened bag stays in ``_cached`` for the other streams of the run."""

    def topic(self, topic: str, stream: str, accepted: tuple[str, ...], key: str) -> tuple[Any, str, int]:
        """The connections, message type and message count of ``topic``; errors name what is there."""
        conns = [c for c in self.connections if c.topic == topic]
        if not conns:
            have = sorted({(c.topic, c.msgtype) for c in self.connections})
            listing = ", ".join(f"{t} ({m})" for t, m in have) or "none"
            if not topic:
                raise InputError(
                    f"{self.label}: inputs.{stream}.{key}: not given, expected one of: {listing}"
                )
            raise InputError(
                f"{self.label}: inputs.{stream}.{key}: no topic {topic} in the bag; it has: {listing}"
            )
        types = sorted({c.msgtype for c in conns})
        if len(types) > 1 or types[0] not in accepted:
            raise InputError(
                f"{self.label}: topic {topic} carries {', '.join(types)}, expected "
                f"{' or '.join(accepted)} for inputs.{stream}.{key}"
            )
        count = sum(int(c.msgcount) for c in conns)
        if count == 0:
            raise InputError(f"{self.label}: topic {topic} has no messages, expected {types[0]} messages")
        return conns, types[0], count

    def raw_blocks(self, conns: Any, topic: str, block: int) -> Iterator[_Raw]:
        """Raw messages of a topic in blocks of ``block``, in the bag's order (receive time). ROS 1
        bags, and ROS 2 bags of one uncompressed sqlite3 or indexed mcap file, are read without
        rosbags' per-message generator (``_Ros1Index.source``, ``_sqlite_source``, ``_mcap_source``)."""
        src = self._fast_source(conns)
        self.route = "rosbags messages()" if src is None else src[0]
        batches = src[1] if src is not None else self._generic_source(conns, block)
        done = 0
        pending: list[_Raw] = []
        have = 0
        try:
            for part in batches:
                pending.append(part)
                have += part.starts.size
                while have >= block:
                    raw = _Raw.join(pending)
                    yield raw.rows(slice(0, block))
                    done += block
                    pending, have = [raw.rows(slice(block, None))], have - block
        except InputError:
            raise
        except Exception as err:  # noqa: BLE001 - a truncated or corrupt bag
            raise InputError(
                f"{self.label}: topic {topic} message {done + have + 1}: cannot read the bag "
                f"(truncated or corrupt?): {_why(err)}"
            ) from None
        if have:
            yield _Raw.join(pending)

    def _generic_source(self, conns: Any, block: int) -> Iterator[_Raw]:
        reader = self._rosbags()
        if self.ros1 is not None or self.sqlite is not None:  # connections of rosbags' own opening
            wanted = {(c.topic, c.msgtype) for c in conns}
            conns = [c for c in reader.connections if (c.topic, c.msgtype) in wanted]
        gen = reader.messages(connections=conns)
        while True:
            raws: list[bytes] = []
            recv: list[int] = []
            for _, ts, raw in gen:
                raws.append(raw)
                recv.append(ts)
                if len(raws) >= block:
                    break
            if not raws:
                return
            yield _Raw.of(raws, np.asarray(recv, np.int64))
            if len(raws) < block:
                return

    def _fast_source(self, conns: Any) -> tuple[str, Iterator[_Raw]] | None:
        """The storage file of a one-file, uncompressed ROS 2 bag, read in bulk; None: use rosbags."""
        if self.ros1 is not None:
            return "ros1 chunk + index records", self.ros1.source(sorted({int(c.id) for c in conns}))
        if self.sqlite is not None:
            return "sqlite3 bulk query", self.sqlite.source(sorted({int(c.id) for c in conns}))
        if not self.ros2:
            return None
        top = getattr(self.reader, "storage", None)
        storages = getattr(top, "storages", [top])
        meta = getattr(top, "metadata", None)
        if len(storages) != 1 or getattr(meta, "compression_mode", None):
            return None
        st = storages[0]
        ids = sorted({int(c.id) for c in conns})
        kind = type(st).__name__
        if kind == "Sqlite3Reader" and isinstance(getattr(st, "path", None), Path):
            return "sqlite3 bulk query", _sqlite_source(st.path, ids)
        if (
            kind == "McapReader"
            and getattr(st, "chunks", None)
            and isinstance(getattr(st, "path", None), Path)
        ):
            chunks = [c for c in st.chunks if any(c.message_index_offsets.get(i) for i in ids)]
            spans = sorted((c.message_start_time, c.message_end_time) for c in chunks)
            if any(b[0] < a[1] for a, b in zip(spans, spans[1:], strict=False)):
                return None  # chunks overlap in time: rosbags merges them
            chunks.sort(key=lambda c: c.message_start_time)
            return "mcap chunk + message index", _mcap_source(st.path, chunks, ids)
        return None

    def deserialize(self, raw: bytes, msgtype: str) -> Any:
        if self.ros2:
            return _typestore(True).deserialize_cdr(raw, msgtype)
        return _typestore(False).deserialize_ros1(raw, msgtype)


#: Opened bags (``_Ros1Index``, ``_Sqlite``, rosbags' readers) by opener, path and the files'
#: size and mtime: the streams of one run read the same bag, which is opened (its index parsed)
#: once. A changed file is opened again; the least recently used bag beyond ``_KEEP`` is closed.
_OPENED: dict[tuple[Any, ...], Any] = {}
_KEEP = 2


def _signature(bag: Path) -> tuple[Any, ...]:
    files = sorted(bag.iterdir()) if bag.is_dir() else [bag]
    stats = tuple((f.name, st.st_size, st.st_mtime_ns) for f in files if f.is_file() for st in [f.stat()])
    return (str(bag.resolve()), stats, os.getpid())  # a forked worker opens its own


def _cached(opener: Any, bag: Path) -> Any:
    sig = _signature(bag)
    key = (opener, sig)
    hit = _OPENED.pop(key, None)
    if hit is None:
        for k in [k for k in _OPENED if k[0] is opener and k[1][0] == sig[0]]:
            _close(_OPENED.pop(k))  # the same bag, changed since
        hit = opener(bag)
    _OPENED[key] = hit
    while len(_OPENED) > _KEEP:
        _close(_OPENED.pop(next(iter(_OPENED))))
    return hit


def _close(opened: Any) -> None:
    try:
        opened.close()
    except Exception:  # noqa: BLE001,S110 - closing a broken bag
        pass


def release() -> None:
    """Close every bag kept open for the streams of a run (also done at exit)."""
    while _OPENED:
        _close(_OPENED.popitem()[1])


atexit.register(release)


def _open_rosbags(bag: Path) -> Any:
    from rosbags.rosbag1 import Reader as Reader1
    from rosbags.rosbag2 import Reader as Reader2

    reader = Reader2(bag) if bag.is_dir() else Reader1(bag)
    reader.open()
    return reader


class _Sqlite:
    """A ROS 2 bag of one uncompressed sqlite3 file: topics from its tables, message counts from
    metadata.yaml. Its messages are fetched in one ordered scan of the message table for all
    topics of the types this reader decodes, and handed out topic by topic (``source``)."""

    def __init__(self, bag: Path):
        import sqlite3

        import yaml

        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        info = yaml.load((bag / "metadata.yaml").read_text(), Loader=loader)["rosbag2_bagfile_information"]  # noqa: S506
        files = info["relative_file_paths"]
        if info.get("storage_identifier") != "sqlite3" or info.get("compression_mode") or len(files) != 1:
            raise ValueError("not one uncompressed sqlite3 file")
        self.path = bag / files[0]
        topics = info["topics_with_message_count"]
        counts = {t["topic_metadata"]["name"]: int(t["message_count"]) for t in topics}
        if not self.path.is_file() or not all(counts.values()):
            raise ValueError("no storage file, or a topic counted 0")
        con = sqlite3.connect(f"file:{self.path}?mode=ro&immutable=1", uri=True)
        try:
            rows = con.execute("SELECT id, name, type, serialization_format FROM topics").fetchall()
        finally:
            con.close()
        if any(r[3] != "cdr" for r in rows) or len({r[1] for r in rows}) != len(rows):
            raise ValueError("a topic not in CDR, or twice")
        self.connections = [_Conn(int(i), name, typ, counts[name]) for i, name, typ, _ in rows]
        self.fetched: dict[int, _Raw] = {}

    def close(self) -> None:
        self.fetched.clear()

    def source(self, ids: list[int]) -> Iterator[_Raw]:
        if len(ids) != 1:
            yield from _sqlite_source(self.path, ids)
            return
        if ids[0] not in self.fetched:
            self._scan(ids[0])
        yield self.fetched.pop(ids[0])  # handed out once: the memory goes with the stream

    def _scan(self, want: int) -> None:
        import sqlite3

        ids = sorted({c.id for c in self.connections if c.msgtype in _LAYOUTS} | {want})
        con = sqlite3.connect(f"file:{self.path}?mode=ro&immutable=1", uri=True)
        try:
            q = ",".join("?" * len(ids))
            rows = con.execute(
                f"SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({q}) ORDER BY timestamp",
                ids,
            ).fetchall()
        finally:
            con.close()
        n = len(rows)
        tid, ts, data = zip(*rows, strict=True) if rows else ((), (), ())
        del rows
        raw = _Raw.of(data, np.fromiter(ts, np.int64, n))
        del data
        topic = np.fromiter(tid, np.int64, n)
        self.fetched = {i: raw.rows(np.flatnonzero(topic == i)) for i in ids}


@functools.lru_cache(maxsize=2)
def _typestore(ros2: bool) -> Any:
    """The default message definitions (for bags without their own), built once per process."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE if ros2 else Stores.ROS1_NOETIC)


def _why(err: BaseException) -> str:
    text = " ".join(str(a) for a in err.args) if err.args else type(err).__name__
    return " ".join(text.split()) or type(err).__name__


class _Conn(NamedTuple):
    id: int
    topic: str
    msgtype: str
    msgcount: int


def _record_header(fh: Any) -> dict[str, bytes]:
    """A ROS 1 record header: u32 length, then fields ``u32 len, name=value``."""
    (n,) = struct.unpack("<I", fh.read(4))
    buf = fh.read(n)
    if len(buf) != n:
        raise ValueError("record header cut short")
    return _fields(buf)


def _fields(buf: bytes) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    i = 0
    while i < len(buf):
        (n,) = struct.unpack_from("<I", buf, i)
        name, _, value = buf[i + 4 : i + 4 + n].partition(b"=")
        out[name.decode()] = value
        i += 4 + n
    return out


def _ros_type(name: str) -> str:
    """ROS 1 ``pkg/Type`` -> ``pkg/msg/Type`` (rosbags' names)."""
    pkg, _, typ = name.rpartition("/")
    return name if "/msg/" in name or not pkg else f"{pkg}/msg/{typ}"


_IDX_DT = np.dtype([("sec", "<u4"), ("nsec", "<u4"), ("off", "<u4")])


class _Ros1Index:
    """A ROS 1 (v2.0) bag's connections and chunk index, read with a few records per chunk.

    Message offsets come from each chunk's index data records as numpy arrays. Anything it does
    not know (encryption, no index, overlapping chunks) raises, and rosbags reads the bag instead.
    """

    def __init__(self, path: Path):
        self.fh = open(path, "rb")  # noqa: SIM115 - closed by close()
        try:
            self._open()
        except BaseException:
            self.fh.close()
            raise

    def _open(self) -> None:
        fh = self.fh
        if fh.readline() != b"#ROSBAG V2.0\n":
            raise ValueError("not a ROS bag v2.0")
        h = _record_header(fh)
        if h.get("op") != b"\x03" or h.get("encryptor"):
            raise ValueError("no bag header, or encrypted")
        (index_pos,) = struct.unpack("<Q", h["index_pos"])
        (n_conn,) = struct.unpack("<I", h["conn_count"])
        (n_chunk,) = struct.unpack("<I", h["chunk_count"])
        if index_pos == 0:
            raise ValueError("not indexed")
        fh.seek(index_pos)
        conns: dict[int, tuple[str, str]] = {}
        for _ in range(n_conn):
            h = _record_header(fh)
            (n,) = struct.unpack("<I", fh.read(4))
            d = _fields(fh.read(n))
            if h.get("op") != b"\x07":
                raise ValueError("expected a connection record")
            conns[struct.unpack("<I", h["conn"])[0]] = (h["topic"].decode(), _ros_type(d["type"].decode()))
        self.chunks: list[tuple[int, int, int, dict[int, int]]] = []
        counts: dict[int, int] = dict.fromkeys(conns, 0)
        for _ in range(n_chunk):
            h = _record_header(fh)
            if h.get("op") != b"\x06" or struct.unpack("<I", h["ver"])[0] != 1:
                raise ValueError("expected a version 1 chunk info record")
            (pos,) = struct.unpack("<Q", h["chunk_pos"])
            t0 = struct.unpack("<II", h["start_time"])
            t1 = struct.unpack("<II", h["end_time"])
            (n,) = struct.unpack("<I", fh.read(4))
            pairs = np.frombuffer(fh.read(n), "<u4").reshape(-1, 2)
            per = {int(c): int(k) for c, k in pairs}
            for c, k in per.items():
                counts[c] = counts.get(c, 0) + k
            self.chunks.append((pos, t0[0] * 10**9 + t0[1], t1[0] * 10**9 + t1[1], per))
        self.connections = [_Conn(c, t, m, counts.get(c, 0)) for c, (t, m) in conns.items()]
        self._chunks_read: dict[int, tuple[str, int, int, dict[int, np.ndarray]]] = {}

    def close(self) -> None:
        self.fh.close()

    def _chunk(self, pos: int, n_conns: int) -> tuple[str, int, int, dict[int, np.ndarray]]:
        """A chunk's compression, data position and size, and its index data records by
        connection (parsed once per opened bag: every stream of a run reads the same chunks)."""
        got = self._chunks_read.get(pos)
        if got is None:
            fh = self.fh
            fh.seek(pos)
            h = _record_header(fh)
            (n,) = struct.unpack("<I", fh.read(4))
            at = fh.tell()
            fh.seek(at + n)
            index: dict[int, np.ndarray] = {}
            for _ in range(n_conns):
                ih = _record_header(fh)
                (m,) = struct.unpack("<I", fh.read(4))
                index[struct.unpack("<I", ih["conn"])[0]] = np.frombuffer(fh.read(m), _IDX_DT)
            got = self._chunks_read[pos] = (h.get("compression", b"none").decode(), at, n, index)
        return got

    def source(self, ids: list[int]) -> Iterator[_Raw]:
        chunks = sorted((c for c in self.chunks if any(c[3].get(i) for i in ids)), key=lambda c: c[1])
        if any(b[1] < a[2] for a, b in zip(chunks, chunks[1:], strict=False)):
            raise ValueError("chunks overlap in time (reindex the bag)")
        import bz2

        import lz4.frame

        whole = _map(self.fh)  # uncompressed chunks are read in place
        for pos, _, _, per in chunks:
            comp, at, n, index = self._chunk(pos, len(per))
            if at + n > whole.size:
                raise ValueError("chunk cut short")
            if comp == "none":
                buf, base = whole, at
            else:
                raw = whole[at : at + n].tobytes()
                data = bz2.decompress(raw) if comp == "bz2" else lz4.frame.decompress(raw)
                buf, base = np.frombuffer(data, np.uint8), 0
            size = n if comp == "none" else buf.size
            parts = [index[i] for i in ids if i in index]
            idx = np.concatenate(parts)
            t = idx["sec"].astype(np.int64) * 1_000_000_000 + idx["nsec"].astype(np.int64)
            order = np.argsort(t, kind="stable")
            t, off = t[order], idx["off"][order].astype(np.int64)
            if off.size and off.max() + 8 > size:
                raise ValueError("index points beyond its chunk")
            hl = _u32(buf, base + off).astype(np.int64)
            if off.size and (off + 8 + hl).max() > size:
                raise ValueError("message record cut short")
            dl = _u32(buf, base + off + 4 + hl).astype(np.int64)
            starts = off + 8 + hl
            if (starts + dl > size).any():
                raise ValueError("message data cut short")
            if off.size:
                o0 = base + int(off[0])
                if _fields(buf[o0 + 4 : o0 + 4 + int(hl[0])].tobytes()).get("op") != b"\x02":
                    raise ValueError("index does not point at message data")
            yield _Raw(buf, base + starts, dl, t)


def _map(fh: Any) -> np.ndarray:
    """The whole file as a read-only uint8 array (a memory map; empty for an empty file)."""
    import mmap

    fh.seek(0, 2)
    if fh.tell() == 0:
        return np.zeros(0, np.uint8)
    return np.frombuffer(mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ), np.uint8)


def _sqlite_source(path: Path, ids: list[int]) -> Iterator[_Raw]:
    """rosbag2 sqlite3 storage: ``messages(topic_id, timestamp, data)``, fetched in batches."""
    import sqlite3

    con = sqlite3.connect(f"file:{path}?mode=ro&immutable=1", uri=True)
    try:
        q = ",".join("?" * len(ids))
        cur = con.execute(
            f"SELECT timestamp, data FROM messages WHERE topic_id IN ({q}) ORDER BY timestamp", ids
        )
        while rows := cur.fetchmany(1 << 16):
            ts, raws = zip(*rows, strict=True)
            yield _Raw.of(raws, np.fromiter(ts, np.int64, len(ts)))
    finally:
        con.close()


def _mcap_source(path: Path, chunks: list[Any], ids: list[int]) -> Iterator[_Raw]:
    """MCAP: per chunk, the channels' message index records (log time, offset) locate the
    messages in the chunk (read in place when uncompressed); lengths come from the record headers,
    all in numpy."""
    import zlib

    from rosbags.rosbag2.storage_mcap import decompress

    rec_dt = np.dtype([("t", "<u8"), ("o", "<u8")])
    with open(path, "rb") as fh:
        whole = _map(fh)
        pending: list[tuple[np.ndarray, np.ndarray, int]] = []
        have = 0
        for c in chunks:
            parts = []
            for cid in ids:
                off = c.message_index_offsets.get(cid)
                if not off:
                    continue
                fh.seek(off)
                head = fh.read(15)
                op, _, ch, nbytes = struct.unpack("<BQHI", head)
                if op != 0x07 or ch != cid:
                    raise ValueError(f"message index at byte {off} is not channel {cid}'s")
                parts.append(np.frombuffer(fh.read(nbytes), rec_dt))
            if not parts:
                continue
            idx = np.concatenate(parts)
            idx = idx[np.argsort(idx["t"], kind="stable")]
            fh.seek(c.chunk_start_offset + 9 + 24)
            (crc,) = struct.unpack("<I", fh.read(4))
            at = c.chunk_start_offset + 9 + 40 + len(c.compression)
            if at + c.compressed_size > whole.size:
                raise ValueError("chunk cut short")
            o = idx["o"].astype(np.int64)
            t = idx["t"].astype(np.int64)
            if not c.compression and c.compressed_size == c.uncompressed_size:
                size = c.uncompressed_size
                if crc and zlib.crc32(whole[at : at + size].data) != crc:
                    raise ValueError("Chunk checksum mismatch.")
                if o.size and (o.max() + 31 > size):
                    raise ValueError("message index points beyond its chunk")
                pending.append((at + o, t, at + size))  # read in place, checked together
                have += o.size
                if have >= 1 << 16:
                    yield _mcap_records(whole, pending)
                    pending, have = [], 0
                continue
            if pending:
                yield _mcap_records(whole, pending)
                pending, have = [], 0
            data = decompress(
                whole[at : at + c.compressed_size].tobytes(), c.compression, c.uncompressed_size, crc
            )
            buf, size = np.frombuffer(data, np.uint8), len(data)
            if o.size and (o.max() + 31 > size):
                raise ValueError("message index points beyond its chunk")
            yield _mcap_records(buf, [(o, t, size)])
        if pending:
            yield _mcap_records(whole, pending)


def _mcap_records(buf: np.ndarray, parts: list[tuple[np.ndarray, np.ndarray, int]]) -> _Raw:
    """Message records at positions ``pos`` of ``buf`` (each part: positions, log times, the end
    of its chunk in ``buf``): their data as a _Raw, after checking opcode and length."""
    pos = np.concatenate([p[0] for p in parts])
    end = np.repeat([p[2] for p in parts], [p[0].size for p in parts])
    opc = buf[pos]
    rec_len = _take(buf, pos + 1, 8).view("<u8")[:, 0].astype(np.int64)
    if (opc != 0x05).any() or (rec_len < 22).any() or (pos + 9 + rec_len > end).any():
        raise ValueError("message index does not point at message records")
    return _Raw(buf, pos + 31, rec_len - 22, np.concatenate([p[1] for p in parts]))


class RosbagReader(BaseReader):
    """ROS bags (docs/ros.md): one topic per stream, FLU/ENU converted to FRD/NED."""

    streams: ClassVar[tuple[str, ...]] = ("imu", "gps", "odometer", "magnetometer")
    format_name = "rosbag"
    streaming = ("imu",)

    @classmethod
    def params_model(cls) -> type[Params]:
        return RosbagParams

    def _check(self, path: Path, stream: str) -> None:
        if stream not in self.streams:
            raise unsupported_stream(path, stream, self.format_name, self.streams)
        p: RosbagParams = self.params
        if p.velocity_topic is not None and stream != "gps":
            raise InputError(f"{path}: inputs.{stream}.velocity_topic: applies to the gps stream only")

    # -- decoding of one topic, in blocks ---------------------------------------------------------
    def _topic_blocks(
        self, bag: _Bag, stream: str, topic: str, key: str, kinds: tuple[str, ...], block: int
    ) -> Iterator[tuple[str, dict[str, np.ndarray], np.ndarray, int]]:
        """(msgtype, fields, t [ns] by the ``time`` option, index of the block's first message)."""
        conns, msgtype, count = bag.topic(topic, stream, kinds, key)
        first = 0
        last_raw: tuple[bytes, int, dict[str, np.ndarray]] | None = None
        for raw in bag.raw_blocks(conns, topic, block):
            try:
                f = decode_buffer(raw, msgtype, bag.ros2)
            except _Truncated as e:
                what = (
                    f"too short for {msgtype} (truncated, or not this message type)"
                    if e.need > e.have
                    else f"{e.have - e.need} more than {msgtype} holds (not this message type?)"
                )
                raise InputError(
                    f"{bag.label}: topic {topic} message {first + e.row + 1}: {e.have} bytes, {what}"
                ) from None
            except ValueError as e:
                i, _, what = str(e).partition(": ")
                raise InputError(f"{bag.label}: topic {topic} message {first + int(i) + 1}: {what}") from None
            n = raw.starts.size
            if first == 0:
                self._cross_check(bag, topic, msgtype, raw.message(0), f, 0, 1)
            last_raw = (raw.message(n - 1), n - 1, f)
            t_ns = f["stamp_ns"] if self.params.time == "header" else raw.recv
            yield msgtype, f, t_ns, first
            first += n
        if last_raw is not None and first > 1:
            self._cross_check(bag, topic, msgtype, last_raw[0], last_raw[2], last_raw[1], first)

    @staticmethod
    def _cross_check(
        bag: _Bag, topic: str, msgtype: str, raw: bytes, f: dict[str, np.ndarray], row: int, index: int
    ) -> None:
        """The fast decoding of one message equals rosbags' deserialisation of it."""
        try:
            m = bag.deserialize(raw, msgtype)
        except Exception as err:  # noqa: BLE001
            raise InputError(
                f"{bag.label}: topic {topic} message {index}: cannot deserialise {msgtype}: {_why(err)}"
            ) from None
        st = m.header.stamp
        want: dict[str, Any] = {
            "stamp_ns": int(getattr(st, "sec", getattr(st, "secs", 0))) * 1_000_000_000
            + int(getattr(st, "nanosec", getattr(st, "nsecs", 0)))
        }
        if msgtype == IMU:
            want["gyro"] = [m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z]
            want["acc"] = [m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z]
        elif msgtype == NAVSAT:
            want["lla"] = [m.latitude, m.longitude, m.altitude]
            want["status"] = m.status.status
            want["cov_type"] = m.position_covariance_type
        elif msgtype in (TWIST, TWIST_COV, ODOM):
            tw = m.twist if msgtype == TWIST else m.twist.twist
            want["linear"] = [tw.linear.x, tw.linear.y, tw.linear.z]
        elif msgtype == MAG:
            want["field"] = [m.magnetic_field.x, m.magnetic_field.y, m.magnetic_field.z]
        for k, v in want.items():
            got = f[k][row]
            if not np.array_equal(
                np.asarray(got), np.asarray(v), equal_nan=np.issubdtype(np.asarray(got).dtype, np.floating)
            ):
                raise InputError(
                    f"{bag.label}: topic {topic} message {index}: fast decoding of {msgtype} field {k} "
                    f"gave {got}, rosbags {v}: unsupported message layout"
                )

    def _times(self, bag: _Bag, topic: str, t_ns: np.ndarray, first: int, prev: int | None) -> np.ndarray:
        tt = t_ns if prev is None else np.concatenate([[prev], t_ns])
        bad = np.flatnonzero(np.diff(tt) <= 0)
        if bad.size:
            j = int(bad[0]) + 1  # the offending message, as an index into tt
            i = j if prev is None else j - 1
            which = "header.stamp" if self.params.time == "header" else "receive time"
            value = float(_stamps_to_s(tt[j : j + 1])[0])
            raise InputError(
                f"{bag.label}: topic {topic} message {first + i + 1}: {which} {value:.9f} s is not "
                "after the previous message's, expected increasing times"
                + (" (time: receive uses the bag's order)" if self.params.time == "header" else "")
            )
        return _stamps_to_s(t_ns)

    def _meta(self, bag: _Bag, topic: str, msgtype: str) -> dict[str, Any]:
        return {
            "format": "rosbag",
            "bag": "ros2" if bag.ros2 else "ros1",
            "topic": topic,
            "msgtype": msgtype,
            "time": "header.stamp" if self.params.time == "header" else "bag receive time",
            "time_system": "ROS time (the bag's clock; usually UTC Unix time)",
            "frames": "FLU/ENU converted to FRD/NED",
            "raw_read": bag.route,
        }

    # -- streams ---------------------------------------------------------------------------------
    def _iter(self, path: Path, stream: str, block_rows: int) -> Iterator[StreamData]:
        p: RosbagParams = self.params
        bag = _Bag(path)
        try:
            src = bag.label
            tracker = ImuTracker(f"{src}: topic {p.topic} message", p.check_units, 1.0, "m/s^2", p.gap_factor)
            last: tuple[np.ndarray, np.ndarray] | None = None
            prev: int | None = None
            for msgtype, f, t_ns, first in self._topic_blocks(
                bag, stream, p.topic, "topic", MSG_TYPES["imu"], block_rows
            ):
                t = self._times(bag, p.topic, t_ns, first, prev)
                prev = int(t_ns[-1])
                gyro = f["gyro"] * _FLU_SIGN  # = f["gyro"] @ FLU_TO_FRD.T, exactly
                acc = f["acc"] * _FLU_SIGN
                for key, name in (("gyro_cov0", "angular_velocity"), ("acc_cov0", "linear_acceleration")):
                    miss = np.flatnonzero(f[key] == -1.0)
                    if miss.size:
                        raise InputError(
                            f"{src}: topic {p.topic} message {first + int(miss[0]) + 1}: "
                            f"{name}_covariance[0] is -1 (the message says it has no {name}), "
                            "expected both rates"
                        )
                if p.instantaneous:
                    gyro, acc, last = interval_averages(gyro, acc, last)
                gaps = tracker.update(t, gyro, acc, np.arange(first + 1, first + 1 + t.size))
                counts = {"gaps": gaps} if gaps else {}
                meta = {
                    **self._meta(bag, p.topic, msgtype),
                    "imu_samples": "instantaneous -> interval averages (trapezoid)"
                    if p.instantaneous
                    else "interval averages",
                    **tracker.meta(),
                }
                yield imu_data(t, gyro, acc, src, counts, meta)
        finally:
            bag.close()

    def _whole(
        self, bag: _Bag, stream: str, topic: str, key: str, kinds: tuple[str, ...]
    ) -> tuple[str, dict[str, np.ndarray], np.ndarray]:
        parts = list(self._topic_blocks(bag, stream, topic, key, kinds, 1 << 20))
        msgtype = parts[0][0]
        fields = {k: np.concatenate([pt[1][k] for pt in parts]) for k in parts[0][1]}
        t_ns = np.concatenate([pt[2] for pt in parts])
        return msgtype, fields, t_ns

    def _read(self, path: Path, stream: str) -> StreamData:
        p: RosbagParams = self.params
        if p.instantaneous is not True and stream != "imu" and "instantaneous" in p.model_fields_set:
            raise InputError(f"{path}: inputs.{stream}.instantaneous: applies to the imu stream only")
        bag = _Bag(path)
        try:
            msgtype, f, t_ns = self._whole(bag, stream, p.topic, "topic", MSG_TYPES[stream])
            src = bag.label
            counts: dict[str, int] = {}
            meta = self._meta(bag, p.topic, msgtype)
            if stream == "odometer":
                t = self._times(bag, p.topic, t_ns, 0, None)
                return StreamData(stream, t, {"speed_mps": f["linear"][:, 0].copy()}, src, counts, meta)
            if stream == "magnetometer":
                t = self._times(bag, p.topic, t_ns, 0, None)
                mag = (f["field"] * 1e6) * _FLU_SIGN
                return StreamData(stream, t, {"mag_uT": mag}, src, counts, meta)
            return self._gps(bag, f, t_ns, counts, meta)
        finally:
            bag.close()

    def _gps(
        self,
        bag: _Bag,
        f: dict[str, np.ndarray],
        t_ns: np.ndarray,
        counts: dict[str, int],
        meta: dict[str, Any],
    ) -> StreamData:
        p: RosbagParams = self.params
        src = bag.label
        status = f["status"].astype(np.int64)
        keep = status != -1
        if (~keep).any():
            counts["no_fix"] = int((~keep).sum())
        if not keep.any():
            raise InputError(
                f"{src}: topic {p.topic}: every NavSatFix has status NO_FIX, expected position fixes"
            )
        idx = np.flatnonzero(keep)
        t_keep = t_ns[idx]
        self._times_kept(bag, p.topic, t_keep, idx)
        t = _stamps_to_s(t_keep)
        lla = f["lla"][idx]
        n = idx.size
        quality = np.zeros(n)
        for code, q in NAVSAT_STATUS_TO_Q.items():
            quality[status[idx] == code] = q
        cov = f["cov"][idx]
        ctype = f["cov_type"][idx].astype(np.int64)
        min_type = {"known": 2, "approximated": 1, "ignore": 99}[p.position_covariance]
        use = ctype >= min_type
        var_ned = cov[:, [4, 0, 8]]  # ENU (E, N, U) diagonal -> N, E, D
        pos_std = np.full((n, 3), np.nan)
        with np.errstate(invalid="ignore"):
            pos_std[use] = np.sqrt(var_ned[use])
        bad_var = use & ~(np.isfinite(var_ned) & (var_ned > 0)).all(axis=1)
        if bad_var.any():
            k = int(np.flatnonzero(bad_var)[0])
            raise InputError(
                f"{src}: topic {p.topic} message {int(idx[k]) + 1}: position_covariance diagonal "
                f"{var_ned[k].tolist()} with covariance_type {int(ctype[k])}, expected positive variances"
            )
        meta["position_covariance_epochs"] = int(use.sum())
        vel = np.full((n, 3), np.nan)
        vel_std = np.full((n, 3), np.nan)
        if p.velocity_topic is not None:
            vtype, vf, vt_ns = self._whole(
                bag, "gps", p.velocity_topic, "velocity_topic", MSG_TYPES["velocity"]
            )
            self._times(bag, p.velocity_topic, vt_ns, 0, None)
            v_ned = vf["linear"] @ ENU_TO_NED.T
            if vtype == TWIST_COV:
                c = vf["cov"][:, [7, 0, 14]]  # twist covariance: linear y (N), x (E), z (U)
                known = (np.isfinite(c) & (c > 0)).all(axis=1)
                v_std = np.full(c.shape, np.nan)
                v_std[known] = np.sqrt(c[known])
            else:
                v_std = np.full(v_ned.shape, np.nan)
            j = np.searchsorted(vt_ns, t_keep)
            lo = np.clip(j - 1, 0, vt_ns.size - 1)
            hi = np.clip(j, 0, vt_ns.size - 1)
            d_lo = np.abs(t_keep - vt_ns[lo])
            d_hi = np.abs(vt_ns[hi] - t_keep)
            best = np.where(d_hi < d_lo, hi, lo)
            dist = np.minimum(d_lo, d_hi)
            tol_ns = int(round(p.velocity_tolerance_s * 1e9))
            ok = dist <= tol_ns
            vel[ok] = v_ned[best[ok]]
            vel_std[ok] = v_std[best[ok]]
            unmatched = int((~ok).sum())
            if unmatched:
                counts["velocity_unmatched"] = unmatched
            unused = vt_ns.size - np.unique(best[ok]).size
            if unused:
                counts["velocity_unused"] = int(unused)
            inexact = int((ok & (dist > 0)).sum())
            if inexact:
                counts["velocity_inexact"] = inexact
            meta.update(
                {
                    "velocity_topic": p.velocity_topic,
                    "velocity_msgtype": vtype,
                    "velocity_match": f"nearest stamp within {p.velocity_tolerance_s:g} s",
                    "velocity_matched": int(ok.sum()),
                    "velocity_max_offset_s": float(dist[ok].max()) * 1e-9 if ok.any() else None,
                }
            )
        cols = {
            "lat_rad": np.deg2rad(lla[:, 0]),
            "lon_rad": np.deg2rad(lla[:, 1]),
            "h_m": lla[:, 2].copy(),
            "vel_n_mps": vel,
            "sats": np.full(n, np.nan),
            "pdop": np.full(n, np.nan),
            "pos_std_m": pos_std,
            "vel_std_mps": vel_std,
            "quality": quality,
        }
        return StreamData("gps", t, cols, src, counts, meta)

    def _times_kept(self, bag: _Bag, topic: str, t_ns: np.ndarray, idx: np.ndarray) -> None:
        bad = np.flatnonzero(np.diff(t_ns) <= 0)
        if bad.size:
            k = int(bad[0]) + 1
            which = "header.stamp" if self.params.time == "header" else "receive time"
            raise InputError(
                f"{bag.label}: topic {topic} message {int(idx[k]) + 1}: {which} "
                f"{float(_stamps_to_s(t_ns[k : k + 1])[0]):.9f} s is not after the previous fix's, "
                "expected increasing times"
            )
