"""The config layer: YAML with line numbers (:mod:`fusionkit.config.yamlio`) -> validated model
(:mod:`fusionkit.config.loader`, whose public names are importable from here)."""

from fusionkit.config import loader
from fusionkit.config.loader import *  # noqa: F403 - the loader's public names, listed once there

__all__ = list(loader.__all__)
