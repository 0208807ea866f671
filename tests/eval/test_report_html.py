"""``report.html`` and ``compare.html``: self-contained pages (read with the standard library's
HTML parser) and, where a Chromium is installed, rendered in it by scripts/check_report_html.py."""

from __future__ import annotations

import base64
import json
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest

from fusionkit.study.report import cmd_compare, cmd_report

from .test_report import FIGURES, make_run

pytest.importorskip("matplotlib", reason="the plot extra (matplotlib) is not installed")

ROOT = Path(__file__).resolve().parents[2]
CHECK = ROOT / "scripts" / "check_report_html.py"
sys.path.insert(0, str(CHECK.parent))
from check_report_html import find_chromium  # noqa: E402

WARNINGS = ["imu: 3 gaps bridged (longest 0.12 s)", {"message": "gps: 2 fixes rejected in a burst"}]


class Page(HTMLParser):
    """Every tag with its attributes, the text of headings and of <pre>."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data):
        self.text.append(data)


def parse(path: Path) -> Page:
    p = Page()
    p.feed(path.read_text(encoding="utf-8"))
    return p


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    run = make_run(tmp_path_factory.mktemp("html"))
    rep = json.loads((run / "report.json").read_text())
    rep["warnings"] = WARNINGS
    (run / "report.json").write_text(json.dumps(rep))
    (run / "provenance.json").write_text(json.dumps({"fusionkit": "0.0-test", "plugins": []}))
    assert cmd_report(run) == 0
    return run


def test_page_is_self_contained_with_every_figure(run_dir):
    page = parse(run_dir / "report.html")
    imgs = [a for t, a in page.tags if t == "img"]
    assert [a["alt"] for a in imgs] == list(FIGURES)
    for a in imgs:
        src = a["src"] or ""
        assert src.startswith("data:image/png;base64,")
        png = base64.b64decode(src.split(",", 1)[1])
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
        assert png == (run_dir / "report" / f"{a['alt']}.png").read_bytes()
    # nothing to fetch: no external script, style sheet, image or frame
    for tag, a in page.tags:
        for key in ("src", "href"):
            v = a.get(key) or ""
            assert not v.startswith(("http:", "https:", "//")), (tag, v)
        assert tag not in ("link", "iframe")
    assert all(not a.get("src") for t, a in page.tags if t == "script")


def test_page_has_metrics_warnings_config_and_provenance(run_dir):
    text = " ".join(parse(run_dir / "report.html").text)
    for h in ("Warnings", "Metrics", "Figures", "Config (resolved.yaml)", "Provenance"):
        assert h in text
    assert "imu: 3 gaps bridged (longest 0.12 s)" in text and "gps: 2 fixes rejected in a burst" in text
    assert "1.000" in text and "0.500" in text  # the outage table of report.json
    assert "hand-made run for the report tests" in text  # resolved.yaml's description
    assert "gate_probability: 0.9999" in text  # the config itself
    assert '"fusionkit": "0.0-test"' in text


def test_no_warnings_says_so(tmp_path):
    from fusionkit.study.html_report import render_run_page
    from fusionkit.study.report import load_run

    run = load_run(make_run(tmp_path), inputs=False)
    assert run.warnings == []
    (tmp_path / "p.html").write_text(render_run_page(run, tmp_path, (), {}))
    text = " ".join(parse(tmp_path / "p.html").text)
    assert "No warnings: nothing was dropped, bridged, rejected or disabled." in text


def test_compare_page_puts_the_runs_side_by_side(tmp_path):
    a = make_run(tmp_path, "a", 1.0)
    b = make_run(tmp_path / "other", "b", 0.5)
    assert cmd_compare(a, b, tmp_path / "cmp") == 0
    page = parse(tmp_path / "cmp" / "compare.html")
    assert [x["alt"] for t, x in page.tags if t == "img"] == ["trajectory", "velocity", "horizontal_error",
                                                             "gains"]  # fmt: skip
    assert sum(1 for t, x in page.tags if t == "div" and x.get("class") == "side") == 1
    text = " ".join(page.text)
    assert text.count("Config (resolved.yaml)") == 2


chromium = pytest.mark.skipif(
    find_chromium() is None, reason="no Chromium (apt-get install chromium-headless-shell)"
)


@chromium
def test_page_renders_in_chromium(run_dir, tmp_path):
    shot = tmp_path / "shot.png"
    r = subprocess.run([sys.executable, str(CHECK), str(run_dir / "report.html"), "--min-plots", "8",
                        "--screenshot", str(shot)], capture_output=True, text=True, timeout=240)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert shot.exists()


@chromium
def test_the_browser_check_can_fail(run_dir, tmp_path):
    bad = tmp_path / "bad.html"
    text = (run_dir / "report.html").read_text()
    bad.write_text(text.replace("<script>", '<img class="plot" alt="broken" src="data:image/png;base64,AAAA">'
                                "<script>undefined_function();</script><script>", 1))  # fmt: skip
    r = subprocess.run([sys.executable, str(CHECK), str(bad)], capture_output=True, text=True, timeout=240)
    assert r.returncode == 1
    assert "undefined_function is not defined" in r.stderr
    assert "figures not decoded: broken" in r.stderr
