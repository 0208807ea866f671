"""Safe YAML that remembers where every value came from.

``load_yaml`` parses with :class:`yaml.SafeLoader` and returns plain data plus a
location map ``{path tuple: "FILE:LINE"}``; ``extends:`` merges (mappings merge,
lists replace, relative paths resolve against the file that names them);
``apply_overrides`` applies ``--set dotted.path=value`` pairs (values parsed as
YAML; list indices as ``a.0.b`` or ``a[0].b``); ``validate`` turns a pydantic
``ValidationError`` into one line per problem, ``FILE:LINE: dotted.path: what
was expected, what was found``.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from fusionkit.errors import InputError

Loc = tuple[Any, ...]
M = TypeVar("M", bound=BaseModel)

__all__ = [
    "Document",
    "load_yaml",
    "load_document",
    "apply_overrides",
    "parse_override",
    "format_path",
    "validation_messages",
    "validate",
    "load_model",
]


@dataclass
class Document:
    """YAML data with the origin of each value.

    Attributes
    ----------
    data : Any           plain Python data (dicts, lists, scalars)
    locs : dict          ``{path tuple: "FILE:LINE"}`` for every mapping key and list item
    source : str         the file the document was read from (for messages)
    base_dir : Path      directory of that file
    """

    data: Any
    locs: dict[Loc, str] = field(default_factory=dict)
    source: str = "<string>"
    base_dir: Path = field(default_factory=Path.cwd)

    def where(self, loc: Loc) -> str:
        """``FILE:LINE`` of ``loc`` or of its nearest located ancestor."""
        loc = tuple(loc)
        while loc:
            if loc in self.locs:
                return self.locs[loc]
            loc = loc[:-1]
        return self.locs.get((), f"{self.source}:1")


class _Loader(yaml.SafeLoader):
    """:class:`yaml.SafeLoader` that also reads exponent floats without a dot or exponent sign
    (``1e-6``, ``2.5e3``) as numbers, as YAML 1.2 does; PyYAML's YAML 1.1 rules make them strings."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _construct(node: yaml.Node, loc: Loc, locs: dict[Loc, str], name: str) -> Any:
    locs[loc] = f"{name}:{node.start_mark.line + 1}"
    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise InputError(
                    f"{name}:{key_node.start_mark.line + 1}: "
                    "YAML merge keys (<<) are not supported, use extends:"
                )
            key = _Loader(" ").construct_object(key_node)  # scalars only
            if not isinstance(key, (str, int, float, bool)) and key is not None:
                raise InputError(f"{name}:{key_node.start_mark.line + 1}: mapping keys must be scalars")
            if key in out:
                raise InputError(
                    f"{name}:{key_node.start_mark.line + 1}: {format_path(loc + (key,))}: "
                    "duplicate key, each key once"
                )
            out[key] = _construct(value_node, loc + (key,), locs, name)
            locs[loc + (key,)] = f"{name}:{key_node.start_mark.line + 1}"
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_construct(v, loc + (i,), locs, name) for i, v in enumerate(node.value)]
    loader = _Loader("")
    try:
        return loader.construct_object(node, deep=True)
    finally:
        loader.dispose()


def _display(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def load_yaml(path: Path | str, text: str | None = None) -> Document:
    """Parse one YAML file safely, keeping line numbers (no ``extends`` handling).

    Raises
    ------
    InputError
        ``FILE:LINE: bad YAML: ...`` for a syntax error, ``FILE: cannot read`` for I/O.
    """
    path = Path(path)
    name = _display(path)
    if text is None:
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise InputError(f"{name}: file not found") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"{name}: cannot read: {exc}") from None
    try:
        node = yaml.compose(text, Loader=_Loader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else 1
        problem = exc.problem or exc.context or "syntax error"
        raise InputError(f"{name}:{line}: bad YAML: {problem}") from None
    except yaml.reader.ReaderError as exc:  # a control character: one line, at its line
        line = text[: exc.position].count("\n") + 1
        raise InputError(
            f"{name}:{line}: bad YAML: unacceptable character #x{exc.character:04x} ({exc.reason})"
            if isinstance(exc.character, int)
            else f"{name}:{line}: bad YAML: {exc.reason}"
        ) from None
    except yaml.YAMLError as exc:
        raise InputError(f"{name}:1: bad YAML: {str(exc).splitlines()[0]}") from None
    locs: dict[Loc, str] = {}
    data = {} if node is None else _construct(node, (), locs, name)
    locs.setdefault((), f"{name}:1")
    return Document(data, locs, name, path.resolve().parent)


def _merge(base: Any, over: Any, base_locs: dict[Loc, str], over_locs: dict[Loc, str], loc: Loc) -> Any:
    if isinstance(base, dict) and isinstance(over, dict) and not _renamed(base, over):
        out = dict(base)
        for key, value in over.items():
            sub = loc + (key,)
            if key in out:
                out[key] = _merge(out[key], value, base_locs, over_locs, sub)
            else:
                out[key] = value
                _copy_locs(over_locs, base_locs, sub)
            if sub in over_locs:
                base_locs[sub] = over_locs[sub]
        return out
    # lists and scalars replace: drop stale locations below loc, take the new ones
    for key in [k for k in base_locs if k[: len(loc)] == loc and len(k) > len(loc)]:
        del base_locs[key]
    _copy_locs(over_locs, base_locs, loc)
    return over


def _renamed(base: dict[Any, Any], over: dict[Any, Any]) -> bool:
    """A slot that names another plugin replaces the parent's mapping (its params belong to the old one)."""
    return "name" in over and "name" in base and over["name"] != base["name"]


def _copy_locs(src: dict[Loc, str], dst: dict[Loc, str], prefix: Loc) -> None:
    for key, value in src.items():
        if key[: len(prefix)] == prefix:
            dst[key] = value


#: Keys whose string values are file paths, resolved against the file that names them.
PATH_KEYS = frozenset({"path", "scenario", "tag_path", "base", "extends"})


def _resolve_paths(data: Any, base_dir: Path) -> Any:
    if isinstance(data, dict):
        out = {}
        for key, value in data.items():
            if key in PATH_KEYS and isinstance(value, str) and value and not value.startswith("<"):
                p = Path(value).expanduser()
                out[key] = str(p if p.is_absolute() else (base_dir / p).resolve())
            else:
                out[key] = _resolve_paths(value, base_dir)
        return out
    if isinstance(data, list):
        return [_resolve_paths(v, base_dir) for v in data]
    return data


def load_document(path: Path | str, _seen: tuple[Path, ...] = ()) -> Document:
    """Load a config file, following ``extends:`` chains and resolving relative paths.

    Every value named by a key in :data:`PATH_KEYS` is made absolute against the
    directory of the file that names it, so a config may extend another one in a
    different folder.
    """
    path = Path(path)
    doc = load_yaml(path)
    if not isinstance(doc.data, dict):
        raise InputError(
            f"{doc.where(())}: expected a mapping at the top level, found {type(doc.data).__name__}"
        )
    real = path.resolve()
    if real in _seen:
        chain = " -> ".join(p.name for p in (*_seen, real))
        raise InputError(f"{doc.where(('extends',))}: extends: circular chain {chain}")
    data = _resolve_paths(doc.data, doc.base_dir)
    parent_ref = data.pop("extends", None)
    if parent_ref is None:
        doc.data = data
        return doc
    refs = parent_ref if isinstance(parent_ref, list) else [parent_ref]
    merged: Any = {}
    locs: dict[Loc, str] = {}
    for ref in refs:
        if not isinstance(ref, str):
            raise InputError(f"{doc.where(('extends',))}: extends: expected a file name, found {ref!r}")
        if not Path(ref).exists():
            raise InputError(f"{doc.where(('extends',))}: extends: file not found: {ref}")
        parent = load_document(ref, (*_seen, real))
        merged = _merge(merged, parent.data, locs, parent.locs, ())
    own_locs = {k: v for k, v in doc.locs.items() if k[:1] != ("extends",)}
    merged = _merge(merged, data, locs, own_locs, ())
    locs[()] = doc.locs[()]
    return Document(merged, locs, doc.source, doc.base_dir)


_INDEX = re.compile(r"\[(\d+)\]")


def parse_override(text: str) -> tuple[list[str | int], Any]:
    """``"a.b[0].c=3"`` -> (``["a", "b", 0, "c"]``, 3). The value is parsed as YAML."""
    if "=" not in text:
        raise InputError(f"--set {text}: expected dotted.path=value")
    key, _, raw = text.partition("=")
    key = _INDEX.sub(r".\1", key.strip())
    parts: list[str | int] = []
    for part in key.split("."):
        if not part:
            raise InputError(f"--set {text}: empty name in the dotted path")
        parts.append(int(part) if part.isdigit() else part)
    try:
        value = yaml.load(raw, Loader=_Loader) if raw.strip() else None  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as exc:
        raise InputError(f"--set {text}: value is not valid YAML: {str(exc).splitlines()[0]}") from None
    return parts, value


def apply_overrides(doc: Document, overrides: Iterable[str]) -> Document:
    """Apply ``--set`` pairs in order; setting a slot's ``name`` resets its params.

    A changed ``name`` in a mapping that also has ``params`` drops those params,
    so ``--set pipeline.damping.name=fixed`` gives that plugin's defaults.
    """
    data = copy.deepcopy(doc.data)
    locs = dict(doc.locs)
    for text in overrides:
        parts, value = parse_override(text)
        node = data
        for i, part in enumerate(parts[:-1]):
            nxt = parts[i + 1]
            if isinstance(node, list):
                if not isinstance(part, int) or part >= len(node):
                    raise InputError(f"--set {text}: {format_path(tuple(parts[: i + 1]))}: no such list item")
                node = node[part]
                continue
            if not isinstance(node, dict):
                raise InputError(f"--set {text}: {format_path(tuple(parts[:i]))} is not a mapping")
            _check_key(text, parts, i, node)
            if part not in node or node[part] is None:
                node[part] = [] if isinstance(nxt, int) else {}
            node = node[part]
        last = parts[-1]
        if isinstance(node, list):
            if not isinstance(last, int) or last > len(node):
                raise InputError(f"--set {text}: {format_path(tuple(parts))}: no such list item")
            if last == len(node):
                node.append(value)
            else:
                node[last] = value
        elif isinstance(node, dict):
            _check_key(text, parts, len(parts) - 1, node)
            if last == "name" and "params" in node and node.get("name") != value:
                node.pop("params")
            node[last] = value
        else:
            raise InputError(f"--set {text}: {format_path(tuple(parts[:-1]))} is not a mapping")
        loc = tuple(parts)
        for key in [k for k in locs if k[: len(loc)] == loc]:
            del locs[key]
        locs[loc] = f"--set {text}"
    return Document(data, locs, doc.source, doc.base_dir)


def _check_key(text: str, parts: list[str | int], i: int, node: dict[Any, Any]) -> None:
    """A list index into an existing mapping is a mistake (``pipeline.aiding.0`` where aiding is
    keyed by name): say so instead of silently adding the key ``0``."""
    part = parts[i]
    if isinstance(part, int) and part not in node and node:
        keys = ", ".join(str(k) for k in node)
        raise InputError(
            f"--set {text}: {format_path(tuple(parts[:i]))} is a mapping, not a list: "
            f"name one of its keys ({keys}) instead of [{part}]"
        )


def format_path(loc: Loc) -> str:
    """``("pipeline", "aiding", "gps", "params", "pos_std_m")`` -> ``pipeline.aiding.gps.params.pos_std_m``;
    list indices as ``[i]``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _data_loc(loc: Loc, data: Any) -> Loc:
    """Map a pydantic error location onto the data: drop union tags and model names."""
    out: list[Any] = []
    node = data
    for part in loc:
        if isinstance(node, dict):
            if part in node:
                out.append(part)
                node = node[part]
                continue
            if node.get("name") == part or node.get("format") == part or node.get("kind") == part:
                continue  # a tagged-union member name
            if isinstance(part, str) and part[:1].isupper():
                continue  # a model-name step (function validators, unions)
            out.append(part)
            node = _MISSING
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            out.append(part)
            node = node[part]
        elif isinstance(node, list) and isinstance(part, str):
            continue
        elif node is not _MISSING and isinstance(part, str):
            continue  # below a value the data has: a union member's step (`float`, `list[float]`)
        else:
            out.append(part)
            node = _MISSING
    return tuple(out)


_MISSING = object()


def _found(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _set_below(doc: Document, loc: Loc) -> str | None:
    """The last ``--set`` argument that gave a value at or below ``loc`` (a model-level check of a
    mapping is about the values in it: point at the ``--set`` the user typed, not the base file)."""
    found = None
    for key, where in doc.locs.items():
        if where.startswith("--set ") and key[: len(loc)] == loc:
            found = where
    return found


def _scalarish(value: Any) -> bool:
    if isinstance(value, (int, float, str, bool)) or value is None:
        return True
    return isinstance(value, list) and len(value) <= 6 and all(isinstance(v, (int, float)) for v in value)


def _merged(errors: list[Any], data: Any) -> list[Any]:
    """Type errors of one value against each member of a union (``float | list[float]``: "a valid
    number", "a valid list") become one error: one problem, one line."""
    out: list[Any] = []
    at: dict[Loc, int] = {}
    for err in errors:
        loc = _data_loc(tuple(err["loc"]), data)
        typed = err["type"].endswith(("_type", "_parsing"))
        if typed and loc in at:
            first = out[at[loc]]
            extra = err["msg"].split(",")[0]
            if extra.startswith("Input should be "):
                extra = extra[len("Input should be ") :]
            first["msg"] = first["msg"].split(",")[0] + f" or {extra}"
            continue
        err = dict(err)
        if typed:
            at[loc] = len(out)
        out.append(err)
    return out


def validation_messages(exc: ValidationError, doc: Document) -> list[str]:
    """One line per problem: ``FILE:LINE: dotted.path: what was expected, what was found``."""
    lines = []
    for err in _merged(exc.errors(include_url=False), doc.data):
        loc = _data_loc(tuple(err["loc"]), doc.data)
        kind = err["type"]
        ctx = err.get("ctx") or {}
        if kind == "extra_forbidden":
            lines.append(f"{doc.where(loc)}: {format_path(loc)}: unknown key, not a setting here")
            continue
        if kind == "missing":
            lines.append(f"{doc.where(loc[:-1])}: {format_path(loc)}: required, not given")
            continue
        if kind in ("union_tag_invalid", "union_tag_not_found"):
            msg = ctx.get("expected_tags", "")
            found = ctx.get("tag", None)
            tag_key = ctx.get("discriminator", "'name'").strip("'")
            where = loc + (tag_key,)
            # union_tag_not_found carries no expected tags: never print an empty "expected one of"
            what = f"unknown plugin {found!r}" if found is not None else "required, not given"
            if msg:
                what += f", expected one of {msg}"
            lines.append(f"{doc.where(where)}: {format_path(where)}: {what}")
            continue
        msg = err["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        found = ""
        if "input" in err and (kind not in ("value_error", "assertion_error") or _scalarish(err["input"])):
            found = f", found {_found(err['input'])}"
        place = doc.where(loc)
        if kind in ("value_error", "assertion_error") and isinstance(err.get("input"), dict):
            place = _set_below(doc, loc) or place
        lines.append(f"{place}: {format_path(loc)}: {msg[:1].lower() + msg[1:]}{found}")
    return lines


def validate(model: type[M], doc: Document, context: Mapping[str, Any] | None = None) -> M:
    """Validate ``doc.data`` against ``model``; raise :class:`InputError` with every problem,
    one per line (the first line alone is a complete message)."""
    try:
        return model.model_validate(doc.data, context=dict(context or {}))
    except ValidationError as exc:
        lines = validation_messages(exc, doc)
        raise InputError("\n".join(lines) if lines else f"{doc.source}: invalid") from None


def load_model(path: Path | str, model: type[M], overrides: list[str] | None = None) -> M:
    """Load ``path`` (following ``extends``), apply ``--set`` overrides, validate into ``model``."""
    doc = apply_overrides(load_document(path), overrides or [])
    return validate(model, doc)
