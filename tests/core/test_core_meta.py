"""Meta-tests: every hook is documented and typed; every shipped config validates; the config-model
cache never hands out a model built for another registry."""

from __future__ import annotations

import gc
import inspect
import typing
from pathlib import Path

import pytest
from pydantic import BaseModel, ValidationError

import fusionkit.config.loader
from fusionkit import hookspecs
from fusionkit.config.loader import config_model, load_config
from fusionkit.config.yamlio import Document, validate, validation_messages
from fusionkit.errors import InputError
from fusionkit.plugin import ComponentSpec, Params, hookimpl

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
#: Sub-folders of configs/ with their own formats (scenarios, ablation grids), checked by their owners.
OWN_FORMATS = ("scenarios", "ablations")


def _hookspecs():
    return [
        (name, fn)
        for name, fn in inspect.getmembers(hookspecs, inspect.isfunction)
        if hasattr(fn, "fusionkit_spec")
    ]


def test_there_are_hookspecs_and_all_are_named_fusionkit_():
    specs = _hookspecs()
    assert {name for name, _ in specs} >= {"fusionkit_register_components"}
    assert all(name.startswith("fusionkit_") for name, _ in specs)
    # nothing in the module looks like a hook without being one
    plain = [
        n
        for n, f in inspect.getmembers(hookspecs, inspect.isfunction)
        if n.startswith("fusionkit_") and not hasattr(f, "fusionkit_spec")
    ]
    assert plain == []


@pytest.mark.parametrize("name, fn", _hookspecs(), ids=[n for n, _ in _hookspecs()])
def test_every_hookspec_has_a_docstring_and_full_annotations(name, fn):
    doc = inspect.getdoc(fn)
    assert doc and len(doc.splitlines()) >= 3, f"{name}: needs a docstring (when called, arguments, returns)"
    sig = inspect.signature(fn)
    hints = typing.get_type_hints(fn)  # also proves the annotations resolve
    for param in sig.parameters:
        assert param in hints, f"{name}: parameter {param!r} has no type annotation"
        assert param in doc, f"{name}: the docstring does not describe {param!r}"
    assert "return" in hints, f"{name}: no return annotation"


def _shipped_configs() -> list[Path]:
    if not CONFIGS.is_dir():
        return []
    return sorted(p for p in CONFIGS.rglob("*.yaml") if p.relative_to(CONFIGS).parts[0] not in OWN_FORMATS)


def test_configs_folder_exists():
    assert CONFIGS.is_dir(), "configs/ is part of the layout (issue 2, item 1)"


def test_run_configs_are_shipped():
    names = {str(p.relative_to(CONFIGS)) for p in _shipped_configs()}
    assert {"paper_adaptive.yaml", "real/drive_0708.yaml"} <= names


@pytest.mark.parametrize(
    "path", _shipped_configs(), ids=[str(p.relative_to(CONFIGS)) for p in _shipped_configs()]
)
def test_every_shipped_config_validates(path):
    fusionkit.manager._cached_registry.cache_clear()
    loaded = load_config(path)  # the installed plugins: what `fusionkit validate` sees
    assert isinstance(loaded.model, BaseModel)
    assert loaded.model.inputs.imu is not None or loaded.model.inputs.simulate is not None


def test_a_missing_union_tag_never_prints_an_empty_choice_list():
    """pydantic reports a missing tag without the expected tags; yamlio must not print
    "expected one of " with nothing after it."""
    from typing import Annotated, Literal, Union

    from pydantic import Field

    class A(BaseModel):
        name: Literal["a"]

    class B(BaseModel):
        name: Literal["b"]

    class Cfg(BaseModel):
        slot: Annotated[Union[A, B], Field(discriminator="name")]  # noqa: UP007

    doc = Document({"slot": {"name": "c"}}, {("slot",): "f.yaml:3", ("slot", "name"): "f.yaml:4"}, "f.yaml")
    with pytest.raises(ValidationError) as info:
        Cfg.model_validate(doc.data)
    assert validation_messages(info.value, doc) == [
        "f.yaml:4: slot.name: unknown plugin 'c', expected one of 'a', 'b'"
    ]
    missing = Document({"slot": {}}, {("slot",): "f.yaml:3"}, "f.yaml")
    with pytest.raises(InputError) as info2:
        validate(Cfg, missing)
    assert str(info2.value) == "f.yaml:3: slot.name: required, not given"


class _P(Params):
    pass


def _plugin(name: str):
    class Plugin:
        @hookimpl
        def fusionkit_register_components(self):
            from fusionkit.plugin import DampingPolicy

            class D(DampingPolicy):
                def __init__(self, p, ctx):
                    pass

                def gains(self, info):
                    return 0.0, 0.0

            return [ComponentSpec("damping", name, _P, D, name)]

    return Plugin()


def test_config_model_is_never_stale_for_a_new_registry():
    """A model cached by ``id(registry)`` was handed to a new registry that CPython placed at a freed
    registry's address (found while writing these tests; the model now lives on the registry). Free
    many registries of one plugin set, then build registries of another in the freed memory: each must
    get a model of its own components."""
    from fusionkit.manager import get_registry

    def damping_of(registry):
        model = config_model(registry)
        assert config_model(registry) is model
        return repr(model.model_fields["pipeline"].annotation.model_fields["damping"].annotation)

    one, two = _plugin("one"), _plugin("two")
    first = [get_registry(plugins=[("one", one)]) for _ in range(300)]
    assert all("damping:one" in damping_of(r) for r in first)
    del first
    gc.collect()
    for i in range(300):
        registry = get_registry(plugins=[("two", two)])
        assert "damping:two" in damping_of(registry), f"registry {i}: stale model {damping_of(registry)}"
        del registry
