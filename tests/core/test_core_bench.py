"""``fusionkit bench``'s navigator figure runs (a short drive) and counts what it ran."""

from fusionkit.cli.bench import bench_navigator


def test_bench_navigator_runs_the_shipped_bench_config():
    fig = bench_navigator(300.0)  # the bench drive aligns for its first minute
    assert fig["what"] == "navigator"
    assert fig["imu_samples"] == 300 * 100  # 100 Hz over the drive
    assert fig["epochs"] > 200 and fig["samples_per_s"] > 0
