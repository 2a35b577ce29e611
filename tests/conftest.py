"""Shared fixtures."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="session")
def hand():
    from handsim.hand import load_hand

    return load_hand("hand15")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
