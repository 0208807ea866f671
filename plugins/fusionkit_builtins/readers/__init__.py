"""Builtin readers (the ``reader`` slot): fusionkit's native CSV and the formats users have.

=================  =======================================================  =====================
name               files                                                    streams
=================  =======================================================  =====================
``fusionkit_csv``  native CSV (``imu.csv``, ``gps.csv``, ``odo.csv``, ...)  all five
``rtklib_pos``     RTKLIB solution ``.pos`` (calendar or week/TOW, LLH/ECEF) gps
``rtklib_imu``     CSV of an IMU logged by RTKLIB + its ``.tag`` time tags    imu
``nmea``           NMEA 0183 GGA/RMC/VTG (+GST, GSA, ZDA)                     gps
``kfgins``         KF-GINS IMU (increments) and GNSS / reference text         imu, gps, reference
``generic_csv``    any delimited text, columns/units/axes declared in config  all five
``rosbag``         ROS 1 .bag, ROS 2 bags (sqlite3, mcap); extra ``ros``     imu, gps, odo., mag.
``parquet``        the native columns in Parquet or Feather (``fast`` extra)  all five
=================  =======================================================  =====================

Every reader returns :class:`fusionkit.plugin.StreamData` in SI units with the canonical
columns, raises :class:`fusionkit.errors.InputError` (``FILE:LINE: what is wrong, what was
expected``) on input it cannot use, and, with ``on_bad_line: skip``, drops isolated bad
lines and counts them in ``StreamData.counts``. IMU readers stream (``iter_blocks``) in
constant memory; the counts of each block are the increments of that block.
See ``docs/readers.md``.

One module per format (``fusionkit_csv``, ``rtklib_pos``, ``rtklib_imu``, ``nmea``,
``kfgins``, ``generic_csv``); what they share is in ``common``.
"""

from __future__ import annotations

from fusionkit.constants import G0
from fusionkit.plugin import ComponentSpec, hookimpl
from fusionkit_builtins.readers.columnar import ColumnarReader
from fusionkit_builtins.readers.common import TimeScale
from fusionkit_builtins.readers.fusionkit_csv import CsvParams, FusionkitCsvReader
from fusionkit_builtins.readers.generic_csv import (
    GENERIC_QUANTITIES,
    ColumnRef,
    GenericCsvParams,
    GenericCsvReader,
)
from fusionkit_builtins.readers.kfgins import KfGinsParams, KfGinsReader
from fusionkit_builtins.readers.nmea import GGA_TO_Q, RMC_MODE_TO_Q, NmeaParams, NmeaReader
from fusionkit_builtins.readers.rosbag import RosbagParams, RosbagReader
from fusionkit_builtins.readers.rtklib_imu import RtklibImuParams, RtklibImuReader, TimeTags, read_time_tags
from fusionkit_builtins.readers.rtklib_pos import RtklibPosParams, RtklibPosReader

__all__ = [
    "ColumnarReader",
    "CsvParams",
    "FusionkitCsvReader",
    "RtklibPosParams",
    "RtklibPosReader",
    "RtklibImuParams",
    "RtklibImuReader",
    "TimeTags",
    "read_time_tags",
    "NmeaParams",
    "NmeaReader",
    "GGA_TO_Q",
    "RMC_MODE_TO_Q",
    "KfGinsParams",
    "KfGinsReader",
    "GenericCsvParams",
    "GenericCsvReader",
    "GENERIC_QUANTITIES",
    "ColumnRef",
    "RosbagParams",
    "RosbagReader",
    "TimeScale",
    "G0",
    "fusionkit_register_components",
]


@hookimpl
def fusionkit_register_components() -> list[ComponentSpec]:
    """The builtin readers (factories are the reader classes: ``cls(params, ctx)``)."""
    return [
        ComponentSpec(
            "reader",
            "fusionkit_csv",
            CsvParams,
            FusionkitCsvReader,
            "fusionkit native CSV (imu.csv, gps.csv, odo.csv, mag.csv, truth.csv)",
        ),
        ComponentSpec(
            "reader",
            "rtklib_pos",
            RtklibPosParams,
            RtklibPosReader,
            "RTKLIB solution .pos: position, velocity, Q, ns, per-epoch std (GPST)",
        ),
        ComponentSpec(
            "reader",
            "rtklib_imu",
            RtklibImuParams,
            RtklibImuReader,
            "IMU CSV logged by RTKLIB (g, deg/s, ms counter) timed by its .tag file",
        ),
        ComponentSpec(
            "reader",
            "nmea",
            NmeaParams,
            NmeaReader,
            "NMEA 0183 GGA/RMC/VTG (GST, GSA, ZDA) with checksums; UTC -> GPST",
        ),
        ComponentSpec(
            "reader",
            "kfgins",
            KfGinsParams,
            KfGinsReader,
            "KF-GINS text: IMU increments, GNSS positions with std, .nav reference",
        ),
        ComponentSpec(
            "reader",
            "generic_csv",
            GenericCsvParams,
            GenericCsvReader,
            "any delimited text: columns, units, axes and time scale declared in config",
        ),
        ComponentSpec(
            "reader",
            "rosbag",
            RosbagParams,
            RosbagReader,
            "ROS 1 .bag / ROS 2 bag (sqlite3, mcap) topics, FLU/ENU -> FRD/NED (extra: ros)",
        ),
        ComponentSpec(
            "reader",
            "parquet",
            CsvParams,
            ColumnarReader,
            "the native columns in Parquet or Arrow/Feather files (needs pyarrow: the fast extra)",
        ),
    ]
