"""The examples in the kernel modules' docstrings run and pass."""

from __future__ import annotations

import doctest

import pytest

from fusionkit.nav import attitude, earth, strapdown


@pytest.mark.parametrize("module", [earth, attitude, strapdown], ids=lambda m: m.__name__)
def test_docstring_examples(module: object) -> None:
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)  # type: ignore[arg-type]
    assert result.attempted > 0
    assert result.failed == 0
