"""docs/writing-a-plugin.md names every public member of the plugin contract.

For every name in ``fusionkit.plugin.__all__``, every hook in ``fusionkit.hookspecs``, every public
method and attribute the slot ABCs define, every field of the records a plugin receives or returns,
and every check, helper and fixture of ``fusionkit.testing``, the page must contain the name in
backticks: as an inline code span that starts with it (``name``, ``name(args)``, ``Class.name``,
``ctx.name``). A member added to the contract without documentation fails here.

It also keeps both pages inside the repository: no absolute machine paths, and every relative link
resolves to a file of the repository.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from pathlib import Path

import pytest

import fusionkit.hookspecs as hookspecs
import fusionkit.plugin as plugin
import fusionkit.testing as testing

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
PLUGIN_DOC = DOCS / "writing-a-plugin.md"
ARCH_DOC = DOCS / "architecture.md"

ABCS = ("Reader", "ImuModel", "Mechanization", "ErrorModel", "AidingSource", "DampingPolicy", "Alignment")
RECORDS = (
    "BuildContext",
    "EpochContext",
    "Fix",
    "AlignmentResult",
    "ErrorModelKernels",
    "Measurement",
    "EpochInfo",
    "ComponentSpec",
    "StreamData",
    "ImuNoise",
)

_FENCE = re.compile(r"^```.*?^```", re.S | re.M)
_SPAN = re.compile(r"`([^`]+)`")
_LEAD = re.compile(r"^(?:[A-Za-z_]\w*(?:\(\))?\.)*([A-Za-z_]\w*)")


def _leading_names(text: str) -> set[str]:
    """The identifier each inline code span starts with (``ctx.mode`` -> ``mode`` and ``ctx``)."""
    prose = _FENCE.sub("", text)
    names: set[str] = set()
    for span in _SPAN.findall(prose):
        span = " ".join(span.split()).lstrip("@")
        m = _LEAD.match(span)
        if not m:
            continue
        names.add(m.group(1))
        head = re.match(r"[A-Za-z_]\w*", span)
        if head:
            names.add(head.group(0))
    return names


@pytest.fixture(scope="module")
def documented() -> set[str]:
    return _leading_names(PLUGIN_DOC.read_text(encoding="utf-8"))


def _abc_members(cls: type) -> list[str]:
    own = [n for n in vars(cls) if not n.startswith("_")]
    annotated = [n for n in vars(cls).get("__annotations__", {}) if not n.startswith("_")]
    return sorted(set(own) | set(annotated))


def _record_fields(cls: type) -> list[str]:
    names = [f.name for f in dataclasses.fields(cls)]
    for n, v in vars(cls).items():
        if not n.startswith("_") and (callable(v) or isinstance(v, (property, classmethod))):
            names.append(n)
    return sorted(set(names))


def _hooks() -> list[str]:
    return sorted(
        n for n, v in vars(hookspecs).items() if n.startswith("fusionkit_") and inspect.isfunction(v)
    )


def _fixtures() -> list[str]:
    return sorted(n for n in vars(testing) if n.startswith("fk_"))


def _expected() -> list[tuple[str, str]]:
    out = [("fusionkit.plugin.__all__", n) for n in plugin.__all__]
    out += [("fusionkit.hookspecs", n) for n in _hooks()]
    for name in ABCS:
        out += [(name, n) for n in _abc_members(getattr(plugin, name))]
    for name in RECORDS:
        out += [(name, n) for n in _record_fields(getattr(plugin, name))]
    out += [("fusionkit.testing.__all__", n) for n in testing.__all__]
    out += [("fusionkit.testing fixtures", n) for n in _fixtures()]
    return out


def test_the_contract_has_members_to_check():
    expected = {name for _, name in _expected()}
    # a few that must be found by the introspection above, or the test checks nothing
    for name in (
        "fusionkit_register_components",
        "kernels",
        "damping_measurement",
        "dt_extrap",
        "heading_pending",
        "move_sensor_errors",
        "iter_blocks",
        "n_states",
        "fk_registry",
    ):
        assert name in expected, name
    assert len(_hooks()) >= 4


def test_every_public_member_is_named_in_writing_a_plugin(documented):
    missing = [f"{owner}.{name}" for owner, name in _expected() if name not in documented]
    assert missing == [], f"docs/writing-a-plugin.md does not name (in backticks): {', '.join(missing)}"


def test_the_span_reader_finds_qualified_and_called_names():
    text = "use `ctx.mode`, `propagate(nav, dt)`, `kernels().system`, `@hookimpl`\n```\n`hidden`\n```\n"
    names = _leading_names(text)
    assert {"mode", "ctx", "propagate", "system", "kernels", "hookimpl"} <= names
    assert "hidden" not in names


@pytest.mark.parametrize("doc", [PLUGIN_DOC, ARCH_DOC], ids=lambda p: p.name)
def test_the_doc_stays_inside_the_repository(doc):
    text = doc.read_text(encoding="utf-8")
    assert not re.search(r"(?<![\w.])/(?:work|home|tmp|Users|opt)/", text), "an absolute machine path"
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if target.startswith(("http://", "https://", "#", "mailto:")):
            continue
        path = (doc.parent / target.split("#", 1)[0]).resolve()
        assert path.is_relative_to(ROOT), f"{doc.name}: link {target} leaves the repository"
        assert path.exists(), f"{doc.name}: link {target} does not resolve"
