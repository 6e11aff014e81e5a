"""Shared test set-up: deterministic hypothesis runs and a seeded generator."""

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

# Deterministic, so a CI failure reproduces on a laptop.
settings.register_profile(
    "book", derandomize=True, max_examples=60, deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("book")


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)
