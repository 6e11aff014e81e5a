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


@pytest.fixture(scope="session")
def book_html():
    """The HTML book, built once per test session the strict way `make book` builds it
    (or the one at $BOOK_HTML)."""
    import os
    from pathlib import Path

    from tools.build_book import ROOT, build

    if os.environ.get("BOOK_HTML"):
        # A book an author already built (a mini build of their pages, see COMMON.md).
        return Path(os.environ["BOOK_HTML"])
    out = ROOT / "_build" / "html"
    code = build(execute=os.environ.get("EXECUTE", "cache"), output=out)
    assert code == 0, f"the book build failed with exit code {code} (see the log above)"
    return out
