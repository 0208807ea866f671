"""``fusionkit run``'s progress display: on a terminal only, after a delay, to 100 %."""

from __future__ import annotations

import functools
import io
import re
from pathlib import Path

import pytest

from fusionkit.cli.progress import RunProgress
from fusionkit.engine import run as run_mod
from fusionkit.engine.run import run_config

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "paper_fixed.yaml"


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture(scope="module")
def runs():
    """One short simulated run, seen by a terminal (plain line and tqdm) and by a pipe."""
    plain, bar, pipe = Tty(), Tty(), io.StringIO()
    progs = [
        RunProgress(plain, delay_s=0.0, use_tqdm=False, min_interval_s=0.0),
        RunProgress(bar, delay_s=0.0),
        RunProgress(pipe, delay_s=0.0),
    ]

    class Fan:
        def update(self, t, t_start, t_end):
            for p in progs:
                p.update(t, t_start, t_end)

        def close(self):
            for p in progs:
                p.close()

    with pytest.MonkeyPatch.context() as mp:  # IMU blocks of 4096 samples: 14 updates
        mp.setattr(run_mod, "load_inputs", functools.partial(run_mod.load_inputs, block_rows=4096))
        report = run_config(CONFIG, [], None, progress=Fan())
    return report, plain.getvalue(), bar.getvalue(), pipe.getvalue()


def test_plain_line_counts_input_seconds_to_the_end(runs):
    _, plain, _, _ = runs
    frames = [f for f in plain.split("\r") if f.startswith("run [")]
    assert frames, plain
    pct = [int(re.search(r"\]\s+(\d+)%", f).group(1)) for f in frames]
    assert pct == sorted(pct) and len(pct) >= 8 and pct[-1] >= 99
    assert plain.endswith("\r\033[K")  # cleared for the summary


def test_tqdm_bar_when_installed(runs):
    pytest.importorskip("tqdm")
    _, _, bar, _ = runs
    assert "run (input seconds)" in bar and "/570 [" in bar and "%|" in bar


def test_quiet_when_not_a_terminal(runs):
    assert runs[3] == ""


def test_nothing_before_the_delay():
    out = Tty()
    p = RunProgress(out, delay_s=60.0, use_tqdm=False)
    for t in range(100):
        p.update(float(t), 0.0, 100.0)
    p.close()
    assert out.getvalue() == ""


def test_the_line():
    assert RunProgress.line(50.0, 200.0, 10.0) == (
        "run [########                      ]  25%  50/200 s of input  10 s, ETA 0m30s"
    )
