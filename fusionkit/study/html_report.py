"""``report.html``: a self-contained page of a run (``fusionkit report``) or of two runs side by
side (``fusionkit compare``).

Self-contained: the figures are the report's PNGs inlined as base64 ``data:`` URIs, the style
and the one small script are inline, nothing is fetched from a network. The figures' data are
already thinned (:data:`fusionkit.study.report.MAX_POINTS` per series) and a PNG's size does not
grow with the run's length, so a 24 h run's page stays a few MB at most.

The script only checks the page itself: it counts the figures that decoded and writes
``data-plots-ok`` / ``data-plots-broken`` on ``<body>`` (``scripts/check_report_html.py`` reads
them in a headless browser).
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["render_run_page", "render_compare_page"]

_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0 auto;max-width:1200px;
padding:0 1.2em 3em;color:#222;background:#fff;line-height:1.4}
h1{font-size:1.5em;border-bottom:2px solid #2e86ab;padding-bottom:.2em}
h2{font-size:1.2em;margin-top:1.6em;color:#1d5870}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:right}
th{background:#eef4f7}td:first-child,th:first-child{text-align:left}
figure{margin:1em 0}figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:.9em;color:#555}
pre{background:#f6f8fa;border:1px solid #ddd;padding:.6em;overflow:auto;max-height:30em;font-size:.8em}
.warn{background:#fff4e5;border-left:4px solid #f18f01;padding:.4em .8em;margin:.3em 0}
.ok{color:#4d9078}.muted{color:#777}
.side{display:grid;grid-template-columns:1fr 1fr;gap:1em}
nav a{margin-right:.8em}
"""

_JS = """
window.addEventListener('load', function () {
  var imgs = document.querySelectorAll('img.plot'), ok = 0, bad = [];
  imgs.forEach(function (im) {
    if (im.complete && im.naturalWidth > 0) { ok += 1; } else { bad.push(im.alt); }
  });
  document.body.setAttribute('data-plots-ok', String(ok));
  document.body.setAttribute('data-plots-broken', bad.join(','));
});
"""


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _num(v: Any, nd: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return _e(v)


def _img(png: Path, name: str, caption: str = "") -> str:
    data = base64.b64encode(png.read_bytes()).decode("ascii")
    cap = f"<figcaption>{_e(caption)}</figcaption>" if caption else ""
    return (
        f'<figure id="fig-{_e(name)}"><img class="plot" alt="{_e(name)}" '
        f'src="data:image/png;base64,{data}">{cap}</figure>'
    )


def _table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    th = "".join(f"<th>{_e(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{th}</tr></thead><tbody>{body}</tbody></table>"


#: The outage metrics shown (report.json ``metrics.windows[*]`` keys).
WINDOW_KEYS = (
    ("rms_n_m", "N RMS [m]"),
    ("rms_e_m", "E RMS [m]"),
    ("rms_vn_mps", "VN RMS [m/s]"),
    ("rms_ve_mps", "VE RMS [m/s]"),
    ("max_h_m", "max horiz [m]"),
    ("end_h_m", "end [m]"),
    ("drift_pct", "drift [%]"),
)


def _window_label(w: Mapping[str, Any], t0: float) -> str:
    if w.get("label"):
        return _e(w["label"])
    return f"{float(w.get('t0', 0)) - t0:g}–{float(w.get('t1', 0)) - t0:g}"


def metrics_html(metrics: Mapping[str, Any] | None, t0: float, title: str = "") -> str:
    """The outage table and the whole-run line of a ``metrics`` (or ``metrics_smoothed``) block."""
    m = metrics or {}
    wins = list(m.get("windows") or [])
    parts = [f"<h3>{_e(title)}</h3>"] if title and (wins or m.get("whole")) else []
    if wins:
        rows = [*wins, {**(m.get("pooled") or {}), "label": "pooled"}] if len(wins) > 1 else wins
        parts.append(
            _table(
                ["outage [s]", *(h for _, h in WINDOW_KEYS)],
                [
                    [
                        _window_label(w, t0),
                        *(_num(w.get(k), 2 if k == "drift_pct" else 3) for k, _ in WINDOW_KEYS),
                    ]
                    for w in rows
                ],
            )
        )
    whole = m.get("whole") or {}
    if whole:
        parts.append(
            "<p>Whole run (navigation epochs): horizontal RMS "
            f"{_num(whole.get('rms_h_m'))} m, vertical RMS {_num(whole.get('rms_v_m'))} m, "
            f"yaw RMS {_num(whole.get('rms_yaw_deg'))} deg.</p>"
        )
    return "".join(parts)


def _warnings_html(warnings: Sequence[Any]) -> str:
    if not warnings:
        return '<p class="ok">No warnings: nothing was dropped, bridged, rejected or disabled.</p>'
    out = []
    for w in warnings:
        if isinstance(w, Mapping):
            text = w.get("message") or w.get("text") or json.dumps(w, sort_keys=True)
        else:
            text = str(w)
        out.append(f'<div class="warn">{_e(text)}</div>')
    return "".join(out)


def _counts_html(report: Mapping[str, Any], windows: Sequence[tuple[float, float]], t0: float) -> str:
    c = report.get("counts") or {}
    if not c:
        return ""
    outs = ", ".join(f"[{a - t0:g}, {b - t0:g}]" for a, b in windows) or "none"
    regime = report.get("regime_time_s") or {}
    reg = ", ".join(f"{k} {float(v):.1f} s" for k, v in regime.items() if isinstance(v, (int, float)))
    nis = report.get("nis") or {}
    nis_rows = [
        [_e(k), _num(v.get("n")), _num(v.get("mean")), _num(v.get("rms"))]
        for k, v in nis.items()
        if isinstance(v, Mapping)
    ]
    rt = report.get("runtime_s")
    return (
        f"<p>IMU samples {_num(c.get('imu_samples'))}; GNSS epochs {_num(c.get('gps_epochs'))} "
        f"(used {_num(c.get('gps_used'))}, rejected {_num(c.get('gps_rejected'))}, "
        f"withheld {_num(c.get('gps_withheld'))}); outages {_e(outs)}"
        + (f"; run time {_num(rt, 2)} s" if isinstance(rt, (int, float)) else "")
        + ".</p>"
        + (f"<p>Time in each regime: {_e(reg)}.</p>" if reg else "")
        + (
            "<p>Innovation statistics per source (NIS per dimension; about 1 when the filter's "
            "noise figures fit the data):</p>" + _table(["source", "n", "mean", "rms"], nis_rows)
            if nis_rows
            else ""
        )
    )


def _run_sections(run: Any, fig_dir: Path, made: Sequence[str], captions: Mapping[str, str]) -> str:
    t0 = run.t_axis0
    rep = run.report
    parts = []
    desc = run.resolved.get("description")
    if desc:
        parts.append(f"<p>{_e(desc)}</p>")
    if t0:
        parts.append(f'<p class="muted">Times are seconds after t0 = {t0:.3f} s (input time scale).</p>')
    parts.append(_counts_html(rep, run.windows, t0))
    parts.append("<h2 id='warnings'>Warnings</h2>" + _warnings_html(run.warnings))
    parts.append("<h2 id='metrics'>Metrics</h2>")
    met = metrics_html(rep.get("metrics"), t0, "forward filter" if rep.get("metrics_smoothed") else "")
    met += metrics_html(rep.get("metrics_smoothed"), t0, "smoothed (RTS)")
    parts.append(met or '<p class="muted">No reference and no outages: no error metrics.</p>')
    if made:
        parts.append("<h2 id='figures'>Figures</h2>")
    for name in made:
        parts.append(_img(fig_dir / f"{name}.png", name, captions.get(name, "")))
    if run.notes:
        parts.append("<h2>Notes</h2><ul>" + "".join(f"<li>{_e(n)}</li>" for n in run.notes) + "</ul>")
    return "".join(parts)


def _config_sections(run: Any) -> str:
    ry = run.dir / "resolved.yaml"
    cfg = ry.read_text(encoding="utf-8") if ry.exists() else "(resolved.yaml missing)"
    prov = (
        json.dumps(run.provenance, indent=2, sort_keys=True)
        if run.provenance
        else "(provenance.json missing)"
    )
    return (
        "<h2 id='config'>Config (resolved.yaml)</h2>"
        f"<pre>{_e(cfg)}</pre><h2 id='provenance'>Provenance</h2><pre>{_e(prov)}</pre>"
    )


def _page(title: str, body: str) -> str:
    return (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>"
        f"<h1>{_e(title)}</h1>{body}<script>{_JS}</script></body></html>\n"
    )


def render_run_page(run: Any, fig_dir: Path, made: Sequence[str], captions: Mapping[str, str]) -> str:
    """The page of one run (a :class:`~fusionkit.study.report.RunData`), figures from ``fig_dir``."""
    nav = (
        "<nav><a href='#warnings'>warnings</a><a href='#metrics'>metrics</a>"
        "<a href='#figures'>figures</a><a href='#config'>config</a><a href='#provenance'>provenance</a></nav>"
    )
    return _page(
        f"Run report: {run.name}", nav + _run_sections(run, fig_dir, made, captions) + _config_sections(run)
    )


def render_compare_page(a: Any, b: Any, fig_dir: Path, made: Sequence[str]) -> str:
    """Two runs side by side: the overlays (figures in ``fig_dir``), then each run's counts,
    warnings, metrics, config and provenance in two columns."""
    t0 = a.t_axis0
    parts = [_metrics_diff(a, b, t0), "<h2 id='figures'>Overlays</h2>"]
    for name in made:
        parts.append(_img(fig_dir / f"{name}.png", name))
    cols = []
    for run in (a, b):
        body = f"<h2>{_e(run.name)}</h2>" + _run_sections(run, fig_dir, (), {})
        cols.append(f"<div>{body}{_config_sections(run)}</div>")
    parts.append(f"<div class='side'>{cols[0]}{cols[1]}</div>")
    return _page(f"Compare: {a.name} vs {b.name}", "".join(parts))


def _metrics_diff(a: Any, b: Any, t0: float) -> str:
    wa = ((a.report.get("metrics") or {}).get("windows")) or []
    wb = ((b.report.get("metrics") or {}).get("windows")) or []
    if not (wa or wb):
        return "<p class='muted'>Neither run has error metrics.</p>"
    rows = []
    for i in range(max(len(wa), len(wb))):
        x = wa[i] if i < len(wa) else {}
        y = wb[i] if i < len(wb) else {}
        span = _window_label(x or y, t0)
        for k, label in WINDOW_KEYS:
            va, vb = x.get(k), y.get(k)
            d = vb - va if isinstance(va, (int, float)) and isinstance(vb, (int, float)) else None
            rows.append([span, _e(label), _num(va), _num(vb), _num(d)])
    return "<h2>Metrics</h2>" + _table(["outage [s]", "metric", a.name, b.name, "B - A"], rows)
