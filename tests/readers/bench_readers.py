"""Reader throughput and memory on generated IMU files (not a test; run by hand).

    .venv/bin/python tests/readers/bench_readers.py [N_LINES]

Writes N_LINES (default 2,000,000) IMU lines in each format to a temporary directory, then reads
each file with ``iter_blocks(path, "imu", 65536)`` in a fresh process, touching every block, and
prints lines per CPU-second (``time.process_time``: fair on a shared machine), wall time and the
peak RSS (VmHWM) above the imports: flat in file length if it does not grow with N_LINES.
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

CHILD = r"""
import json, sys, time
from pathlib import Path
import fusionkit_builtins.readers as R
fmt, path = sys.argv[1], Path(sys.argv[2])
reader = {
    "fusionkit_csv": lambda: R.FusionkitCsvReader(R.CsvParams()),
    "generic_csv": lambda: R.GenericCsvReader(R.GenericCsvParams(columns={"t": "t",
        "gyro": ["gx_radps", "gy_radps", "gz_radps"], "acc": ["ax_mps2", "ay_mps2", "az_mps2"]})),
    "rtklib_imu": lambda: R.RtklibImuReader(R.RtklibImuParams()),
    "kfgins": lambda: R.KfGinsReader(R.KfGinsParams()),
}[fmt]()
def hwm_mb():  # peak RSS of this process image (VmHWM; ru_maxrss would include the parent's)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
base = hwm_mb()
w0, c0, n = time.perf_counter(), time.process_time(), 0
for b in reader.iter_blocks(path, "imu", 1 << 16):
    n += len(b)
    b.columns["acc_mps2"].sum()
wall, cpu = time.perf_counter() - w0, time.process_time() - c0
rss = hwm_mb()
print(json.dumps({"lines": n, "wall_s": wall, "cpu_s": cpu, "rss_over_imports_mb": rss - base}))
"""


def make_files(n: int, out: Path) -> dict[str, tuple[str, Path]]:
    rng = np.random.default_rng(1)
    files = {
        "native": ("fusionkit_csv", out / "imu.csv"),
        "simulator": ("fusionkit_csv", out / "imu_sim.csv"),
        "generic": ("generic_csv", out / "imu.csv"),
        "rtklib": ("rtklib_imu", out / "raw.csv"),
        "kfgins": ("kfgins", out / "kf.txt"),
        "17g": ("fusionkit_csv", out / "imu_17g.csv"),
    }
    head = "t,gx_radps,gy_radps,gz_radps,ax_mps2,ay_mps2,az_mps2\n"
    fmt_native = "%.6f,%.9f,%.9f,%.9f,%.7f,%.7f,%.7f\n"
    fmt_sim = "%.9f," + ",".join(["%.10e"] * 6) + "\n"
    fmt_17g = ",".join(["%.17g"] * 7) + "\n"
    fmt_raw = "%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%d\n"
    fmt_kf = "%.4f %.12f %.12f %.12f %.10f %.10f %.10f\n"
    with (
        open(out / "imu.csv", "w") as f1,
        open(out / "imu_sim.csv", "w") as f2,
        open(out / "imu_17g.csv", "w") as f3,
        open(out / "raw.csv", "w") as f4,
        open(out / "kf.txt", "w") as f5,
    ):
        for f in (f1, f2, f3):
            f.write(head)
        for s in range(0, n, 200_000):
            k = min(200_000, n - s)
            i = s + np.arange(k)
            t = (i + 1) * 0.01
            g = rng.normal(size=(k, 3)) * 0.01
            a = rng.normal(size=(k, 3)) * 0.1 + [0.0, 0.0, -9.80665]
            rows = np.column_stack([t, g, a]).ravel().tolist()
            f1.write((fmt_native * k) % tuple(rows))
            f2.write((fmt_sim * k) % tuple(rows))
            f3.write((fmt_17g * k) % tuple(rows))
            raw = np.column_stack([a / 9.80665, np.rad2deg(g), 261906 + 10 * i])
            f4.write((fmt_raw * k) % tuple(raw.ravel().tolist()))
            kf = np.column_stack([243000 + t, g * 0.01, a * 0.01])
            f5.write((fmt_kf * k) % tuple(kf.ravel().tolist()))
    # a time-tag file for raw.csv: a record every 15 lines, a 100 ppm clock
    data = (out / "raw.csv").read_bytes()
    nl = np.flatnonzero(np.frombuffer(data, np.uint8) == 10)
    t0 = 1752003261.854
    recs = b"".join(
        struct.pack("<II", int(j * 10 * 1.0001) + 50, int(nl[j] + 1))
        for j in range(14, nl.size, 15)
    )
    hdr = b"TIMETAG RTKLIB demo5".ljust(60, b"\0") + struct.pack("<IId", 1, int(t0), t0 - int(t0))
    (out / "raw.csv.tag").write_bytes(hdr + recs)
    return files


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 2_000_000
    with tempfile.TemporaryDirectory() as tmp:
        files = make_files(n, Path(tmp))
        cols = ("B/line", "Mlines/cpu-s", "wall s", "RSS MB")
        print(f"{'file':10s} {'reader':14s} " + " ".join(f"{c:>12s}" for c in cols))
        for label, (fmt, path) in files.items():
            cmd = [sys.executable, "-c", CHILD, fmt, str(path)]
            res = subprocess.run(cmd, capture_output=True, text=True, check=True)
            r = json.loads(res.stdout.strip().splitlines()[-1])
            bpl = path.stat().st_size / n
            print(
                f"{label:10s} {fmt:14s} {bpl:12.0f} {r['lines'] / r['cpu_s'] / 1e6:12.2f} "
                f"{r['wall_s']:12.2f} {r['rss_over_imports_mb']:12.0f}"
            )


if __name__ == "__main__":
    main()
