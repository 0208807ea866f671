"""fusionkit's builtin plugins.

Registered through the ``fusionkit`` entry-point group in the root
``pyproject.toml``, exactly like a third party's; the core (``fusionkit``)
never imports this package.
"""
