"""The config layer: YAML with line numbers (:mod:`fusionkit.config.yamlio`) -> validated model
(:mod:`fusionkit.config.loader`)."""

from fusionkit.config.loader import (
    DEFAULT_FORMAT,
    LoadedConfig,
    config_model,
    load_config,
    registry_for,
    resolve,
    resolve_document,
    validate_data,
)

__all__ = [
    "DEFAULT_FORMAT",
    "LoadedConfig",
    "resolve",
    "resolve_document",
    "registry_for",
    "config_model",
    "load_config",
    "validate_data",
]
