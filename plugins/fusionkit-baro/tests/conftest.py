"""Fixtures for the plugin's tests: fusionkit ships them in ``fusionkit.testing``.

(In a top-level conftest ``pytest_plugins = ["fusionkit.testing"]`` does the same.)
"""

from fusionkit.testing import (  # noqa: F401 - fixtures are found by name
    fk_build_context,
    fk_epoch_infos,
    fk_error_model,
    fk_nav_state,
    fk_noise,
    fk_registry,
)
