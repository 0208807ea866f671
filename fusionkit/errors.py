"""Errors for people.

:class:`InputError` carries one line that names where the problem is
(``FILE:LINE: what is wrong, what was expected`` or ``FILE: dotted.path: ...``);
the CLI prints it and exits with code 2, without a traceback.
"""

from __future__ import annotations


class InputError(Exception):
    """Bad input or usage: a config, a data file, a command-line value.

    Parameters
    ----------
    message : str
        One line, ``FILE:LINE: what is wrong, what was expected``.
    """

    exit_code = 2


class PluginError(InputError):
    """A plugin could not be loaded or registered (duplicate name, failing entry point)."""
