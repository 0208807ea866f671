"""Fixtures of the filter tests (helpers live in ``fk_filter_helpers``)."""

from __future__ import annotations

import pytest
from fk_filter_helpers import imu_noise

from fusionkit.plugin import ImuNoise


@pytest.fixture
def noise() -> ImuNoise:
    """A tactical/automotive-grade IMU with distinct per-axis figures."""
    return imu_noise()
