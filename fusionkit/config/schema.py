"""The run config's JSON Schema for editors: ``fusionkit schema``.

pydantic's schema of the config model describes a *complete, tagged* config. Users write less,
and :func:`fusionkit.config.loader.load_config` accepts it; the schema says the same:

- ``extends: FILE`` (or a list) is a key; a config that extends another may leave out anything,
  ``inputs`` included (the parent gives it), so its keys are checked without ``required``;
- a slot without ``name`` is the slot's default plugin, a stream without ``format`` the
  ``fusionkit_csv`` reader, an aiding source without ``name`` the plugin of its key
  (``pipeline.aiding.gps: {params: ...}``); in a config that extends another, the parent's plugin,
  so any plugin's params are accepted there;
- ``pipeline.aiding.KEY: null`` removes a source the parent had.

Editors that read the OpenAPI ``discriminator`` keyword keep it (inside ``then``).
"""

from __future__ import annotations

from typing import Any

from fusionkit.config.loader import DEFAULT_FORMAT, SLOT_DEFAULTS, config_model
from fusionkit.manager import Registry

__all__ = ["config_schema"]

_REF = "#/$defs/"
_PARTIAL = "partial_"


def _partial(node: Any) -> Any:
    """A copy without ``required`` anywhere, its references pointing at the partial definitions."""
    if isinstance(node, dict):
        out: dict[str, Any] = {}
        for key, value in node.items():
            if key == "required":
                continue
            if key == "$ref" and isinstance(value, str) and value.startswith(_REF):
                out[key] = _REF + _PARTIAL + value[len(_REF) :]
            elif key == "mapping" and isinstance(value, dict):
                out[key] = {k: _REF + _PARTIAL + v[len(_REF) :] for k, v in value.items()}
            else:
                out[key] = _partial(value)
        return out
    if isinstance(node, list):
        return [_partial(v) for v in node]
    return node


def _default_ref(tag: str, mapping: dict[str, str], prefix: str) -> str | None:
    """The member used when the tag is left out: the slot's default plugin, or the default reader."""
    if tag == "format":
        return mapping.get(DEFAULT_FORMAT)
    for slot, name in SLOT_DEFAULTS.items():
        ref = mapping.get(name)
        if ref is not None and ref.startswith(f"{_REF}{prefix}{slot}_"):
            return ref
    return None


def _tagged(node: dict[str, Any], partial: bool, fallback: str | None) -> dict[str, Any]:
    """``oneOf`` + ``discriminator`` -> if the tag is given: that member; else the default member
    (a complete config), any member (a config that extends another), or "the tag is required"."""
    tag = node["discriminator"]["propertyName"]
    members = node["oneOf"]
    if partial:
        otherwise: dict[str, Any] = {"anyOf": members}
    elif fallback is not None:
        otherwise = {"$ref": fallback}
    else:
        otherwise = {"required": [tag]}
    rest = {k: v for k, v in node.items() if k not in ("oneOf", "discriminator")}
    return {
        **rest,
        "if": {"required": [tag]},
        "then": {"oneOf": members, "discriminator": node["discriminator"]},
        "else": otherwise,
    }


def _unions(node: Any, partial: bool) -> Any:
    prefix = _PARTIAL if partial else ""
    if isinstance(node, dict):
        node = {k: _unions(v, partial) for k, v in node.items()}
        if "discriminator" in node and "oneOf" in node:
            d = node["discriminator"]
            return _tagged(node, partial, _default_ref(d["propertyName"], d.get("mapping", {}), prefix))
        return node
    if isinstance(node, list):
        return [_unions(v, partial) for v in node]
    return node


def _aiding(pipeline: dict[str, Any], partial: bool) -> None:
    """``pipeline.aiding``: keyed by name; a key that names a plugin defaults to it; null removes."""
    aiding = pipeline.get("properties", {}).get("aiding")
    if not isinstance(aiding, dict):
        return
    union = aiding.get("additionalProperties")
    null = {"type": "null"}
    if isinstance(union, dict) and "then" in union:  # already a tagged union (see _unions)
        union = {"oneOf": union["then"]["oneOf"], "discriminator": union["then"]["discriminator"]}
    if isinstance(union, dict) and "discriminator" in union:
        mapping = union["discriminator"].get("mapping", {})
        aiding["properties"] = {
            name: {"anyOf": [null, _tagged(union, partial, ref)]} for name, ref in sorted(mapping.items())
        }
        aiding["additionalProperties"] = {"anyOf": [null, _tagged(union, partial, None)]}
    elif isinstance(union, dict):  # one aiding plugin installed: no union
        aiding["additionalProperties"] = {"anyOf": [null, union]}


def _untag_required(defs: dict[str, Any]) -> None:
    """Tags (``name``, ``format``) are never required: they default (see the module doc)."""
    for d in defs.values():
        props = d.get("properties", {})
        req = d.get("required")
        if not req:
            continue
        d["required"] = [r for r in req if not (r in ("name", "format") and "const" in props.get(r, {}))]
        if not d["required"]:
            del d["required"]


def config_schema(registry: Registry) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a run config, for the installed plugins."""
    schema = config_model(registry).model_json_schema()
    defs: dict[str, Any] = schema.pop("$defs", {})
    title = schema.pop("title", "RunConfig")
    _untag_required(defs)
    root = dict(schema)  # properties, required, additionalProperties, type
    partial_defs = {_PARTIAL + k: _partial(v) for k, v in defs.items()}
    partial_root = _partial(root)
    for name, d in defs.items():
        defs[name] = _unions(d, partial=False)
        if name == "Pipeline":
            _aiding(defs[name], partial=False)
    for name, d in partial_defs.items():
        partial_defs[name] = _unions(d, partial=True)
        if name == _PARTIAL + "Pipeline":
            _aiding(partial_defs[name], partial=True)
    root = _unions(root, partial=False)
    partial_root = _unions(partial_root, partial=True)
    extends = {
        "anyOf": [{"type": "string"}, {"type": "array", "items": {"type": "string"}, "minItems": 1}],
        "description": "the config(s) this one builds on (relative to this file): mappings merge, "
        "lists replace",
    }
    complete = "RunConfig" if "RunConfig" not in defs else "RunConfig_complete"
    defs[complete] = {**root, "title": "a complete run config (no extends)"}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": {"extends": extends, **partial_root.get("properties", {})},
        "additionalProperties": False,
        # a config without extends must be complete; one with extends gets the rest from its parent
        "if": {"not": {"required": ["extends"]}},
        "then": {"$ref": _REF + complete},
        "$defs": {**defs, **partial_defs},
    }
