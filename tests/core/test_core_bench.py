"""``fusionkit bench``'s navigator figure runs (a short drive) and counts what it ran."""

from fusionkit.cli.bench import bench_navigator


def test_bench_navigator_runs_the_shipped_bench_config():
    fig = bench_navigator(300.0)  # the bench drive aligns for its first minute
    assert fig["what"] == "navigator"
    assert fig["imu_samples"] == 300 * 100  # 100 Hz over the drive
    assert fig["epochs"] > 200 and fig["samples_per_s"] > 0


def test_run_report_carries_a_timing_split_that_adds_up(tmp_path):
    """report.json's timing block: the parts (read, jit, navigate, write) are non-negative and,
    being disjoint, add up to no more than the whole run; the IMU was read and written."""
    import json
    from pathlib import Path

    from fusionkit.engine.run import run_config

    cfg = Path(__file__).resolve().parents[2] / "configs" / "bench.yaml"
    run_config(cfg, ["inputs.simulate.duration_s=150"], tmp_path)
    timing = json.loads((tmp_path / "report.json").read_text())["timing"]
    parts = [timing[k] for k in ("read_s", "jit_s", "navigate_s", "write_s")]
    assert timing["clock"] == "wall" and min(parts) >= 0.0 and timing["write_s"] > 0.0
    assert sum(parts) <= timing["run_s"] * 1.001 + 1e-3
    assert timing["navigate_s"] > 0.0 and timing["files_s"] >= 0.0


def test_e2e_drives_cover_the_required_rates():
    from fusionkit.study.bench import E2E_DRIVES

    assert E2E_DRIVES["1h_gnss1"]["gps_hz"] == 1.0 and E2E_DRIVES["1h_gnss1"]["default"]
    fast = E2E_DRIVES["1h_gnss10_odo10_nhc"]
    assert fast["gps_hz"] == 10.0 and "pipeline.aiding.odometer.params.role=update" in fast["sets"]
    assert not E2E_DRIVES["24h_gnss1"]["default"]  # on request only
