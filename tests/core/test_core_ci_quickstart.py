"""CI runs the README quick-start commands as written: .ci/run takes them from its first sh block."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _readme_quickstart() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"^```sh\n(.*?)^```$", text, re.S | re.M)
    assert block is not None
    return block.group(1).splitlines()


def test_ci_runs_the_readme_quickstart_commands_as_written() -> None:
    first, second = _readme_quickstart()
    assert ".venv/bin/pip install -q . " in first and "fusionkit run configs/paper_adaptive.yaml" in first
    assert "pip install -q -e '.[dev]' -e plugins/fusionkit-baro" in second and "pytest" in second
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    extract = next(line for line in ci.splitlines() if line.startswith("mapfile -t quickstart"))
    done = subprocess.run(
        ["bash", "-c", f"{extract}\nprintf '%s\\n' \"${{quickstart[@]}}\""],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    assert done.stdout.splitlines() == [first, second]
    assert 'bash -euo pipefail -c "$cmd"' in ci  # each run verbatim, in this clone
