"""The plugin manager and the component registry.

``get_plugin_manager()`` loads every distribution's ``fusionkit`` entry points
(the builtins arrive the same way as a third party's), one at a time, naming
the distribution and version when one fails; it honours a block-list and ends
with ``check_pending()``. ``get_plugin_manager(plugins=[...])`` registers only
the given plugin objects: the test seam. Nothing happens at import time.

:class:`Registry` collects the :class:`~fusionkit.plugin.ComponentSpec` records,
rejects a duplicate name by naming both providers, and sorts them so runs are
reproducible.
"""

from __future__ import annotations

import importlib.metadata as md
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import pluggy

from fusionkit import hookspecs
from fusionkit.errors import PluginError
from fusionkit.plugin import SLOTS, ComponentSpec

__all__ = ["ENTRY_POINT_GROUP", "Provider", "Registry", "get_plugin_manager", "get_registry"]

#: The entry-point group every plugin distribution registers under.
ENTRY_POINT_GROUP = "fusionkit"


@dataclass(frozen=True)
class Provider:
    """Who provides a plugin: its plugin name and distribution."""

    plugin: str
    dist: str
    version: str

    def __str__(self) -> str:
        return f"{self.plugin} ({self.dist} {self.version})"


def _normalise_disable(disable: Iterable[str]) -> frozenset[str]:
    out = set()
    for item in disable:
        item = item.strip()
        if item.startswith("no:"):
            item = item[3:]
        if item:
            out.add(item)
    return frozenset(out)


def get_plugin_manager(
    plugins: Sequence[Any] | None = None, disable: Iterable[str] = ()
) -> pluggy.PluginManager:
    """A plugin manager with the fusionkit hookspecs and the plugins loaded.

    Parameters
    ----------
    plugins : sequence, optional
        Register exactly these plugin objects (modules or instances) and skip the
        entry points: the test seam. Items may be ``(name, obj)`` pairs.
    disable : iterable of str
        Plugin (entry-point) names not to load (``-p no:NAME``, ``--disable NAME``,
        ``plugins.disable`` in config).

    Raises
    ------
    PluginError
        An entry point failed to import (message names the distribution and version),
        or a hook implementation does not match its spec.
    """
    blocked = _normalise_disable(disable)
    pm = pluggy.PluginManager(ENTRY_POINT_GROUP)
    pm.add_hookspecs(hookspecs)
    providers: dict[str, Provider] = {}
    if plugins is not None:
        for i, item in enumerate(plugins):
            name, obj = item if isinstance(item, tuple) else (getattr(item, "__name__", f"plugin{i}"), item)
            if name in blocked:
                continue
            providers[name] = Provider(name, "<test>", "0")
            _register(pm, obj, name, providers[name])
    else:
        for ep in sorted(md.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
            dist = ep.dist.name if ep.dist is not None else "<unknown>"
            version = ep.dist.version if ep.dist is not None else "?"
            if ep.name in blocked or pm.get_plugin(ep.name) is not None:
                if ep.name not in blocked:
                    other = providers[ep.name]
                    raise PluginError(
                        f"plugin name {ep.name!r} is registered twice: by {other.dist} {other.version} "
                        f"and by {dist} {version}"
                    )
                continue
            try:
                obj = ep.load()
            except Exception as exc:  # noqa: BLE001 - any import failure is reported, not raised raw
                raise PluginError(
                    f"plugin {ep.name!r} ({ep.value}) from distribution {dist} {version} failed to load: "
                    f"{type(exc).__name__}: {exc}"
                ) from None
            providers[ep.name] = Provider(ep.name, dist, version)
            _register(pm, obj, ep.name, providers[ep.name])
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        name = pm.get_name(exc.plugin) or "?"
        who = providers.get(name, name)
        what = str(exc).replace(f" in plugin {exc.plugin!r}", "")
        hooks = ", ".join(sorted(n for n in dir(hookspecs) if n.startswith("fusionkit_")))
        raise PluginError(f"plugin {who}: {what}, expected one of {hooks}") from None
    pm.fusionkit_providers = providers  # type: ignore[attr-defined]
    return pm


def _register(pm: pluggy.PluginManager, obj: Any, name: str, provider: Provider) -> None:
    """``pm.register`` with pluggy's (multi-line) validation error turned into one PluginError line."""
    try:
        pm.register(obj, name=name)
    except pluggy.PluginValidationError as exc:
        detail = "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())
        raise PluginError(f"plugin {provider}: {detail}") from None


class Registry:
    """Components by slot and name, built from a plugin manager."""

    def __init__(self, pm: pluggy.PluginManager):
        self.pm = pm
        self.providers: dict[str, Provider] = getattr(pm, "fusionkit_providers", {})
        self._specs: dict[tuple[str, str], tuple[ComponentSpec, Provider]] = {}
        for impl in pm.hook.fusionkit_register_components.get_hookimpls():
            plugin_name = pm.get_name(impl.plugin) or "?"
            provider = self.providers.get(plugin_name, Provider(plugin_name, "?", "?"))
            try:
                specs: Any = impl.function()
            except Exception as exc:  # noqa: BLE001
                raise PluginError(
                    f"plugin {provider}: fusionkit_register_components failed: {type(exc).__name__}: {exc}"
                ) from None
            if specs is not None and not isinstance(specs, (list, tuple)):
                raise PluginError(
                    f"plugin {provider}: fusionkit_register_components returned {type(specs).__name__}, "
                    "expected a list of ComponentSpec"
                )
            for spec in specs or []:
                self._add(spec, provider)
        self._specs = dict(sorted(self._specs.items()))

    def _add(self, spec: ComponentSpec, provider: Provider) -> None:
        if not isinstance(spec, ComponentSpec):
            raise PluginError(f"plugin {provider}: registered {spec!r}, expected a ComponentSpec")
        if spec.slot not in SLOTS:
            raise PluginError(
                f"plugin {provider}: component {spec.name!r} names slot {spec.slot!r}, "
                f"expected one of {', '.join(SLOTS)}"
            )
        key = (spec.slot, spec.name)
        if key in self._specs:
            _, other = self._specs[key]
            raise PluginError(
                f"{spec.slot} component {spec.name!r} is provided twice: by {other} and by {provider}"
            )
        self._specs[key] = (spec, provider)

    def names(self, slot: str) -> list[str]:
        """Registered component names of a slot, sorted."""
        return [name for (s, name) in self._specs if s == slot]

    def specs(self, slot: str | None = None) -> list[tuple[ComponentSpec, Provider]]:
        """Records (and providers) of one slot or of all, sorted by slot and name."""
        return [v for (s, _), v in self._specs.items() if slot is None or s == slot]

    def choices(self, slot: str) -> str:
        """``name (provider), ...`` for messages about an unknown name."""
        items = [f"{spec.name} ({prov.dist})" for spec, prov in self.specs(slot)]
        return ", ".join(items) if items else "none installed"

    def get(self, slot: str, name: str) -> ComponentSpec:
        """The record of ``slot``/``name``; :class:`PluginError` listing the choices if unknown."""
        try:
            return self._specs[(slot, name)][0]
        except KeyError:
            raise PluginError(
                f"unknown {slot} plugin {name!r}; installed: {self.choices(slot)}"
            ) from None

    def provider(self, slot: str, name: str) -> Provider:
        return self._specs[(slot, name)][1]

    def build(self, slot: str, name: str, params: Any, ctx: Any) -> Any:
        """Instantiate a component through its factory."""
        return self.get(slot, name).factory(params, ctx)


@lru_cache(maxsize=8)
def _cached_registry(disable: frozenset[str]) -> Registry:
    return Registry(get_plugin_manager(disable=disable))


def get_registry(disable: Iterable[str] = (), plugins: Sequence[Any] | None = None) -> Registry:
    """The registry of installed plugins (cached per block-list), or of ``plugins`` only."""
    if plugins is not None:
        return Registry(get_plugin_manager(plugins=plugins, disable=disable))
    return _cached_registry(_normalise_disable(disable))
