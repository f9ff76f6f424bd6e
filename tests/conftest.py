"""Shared test fixtures: the real-data folder and seeded random generators."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    """``$KNEEOPT_SHARED_DATA`` or ``../shared/data`` next to the repository."""
    env = os.environ.get("KNEEOPT_SHARED_DATA")
    return Path(env) if env else ROOT.parent / "shared" / "data"


@pytest.fixture
def shared_data() -> Path:
    """The real data folder; skips (or fails with KNEEOPT_REQUIRE_SHARED_DATA=1) when missing."""
    d = shared_data_dir()
    if not d.is_dir():
        msg = f"real data folder {d} not found (set KNEEOPT_SHARED_DATA)"
        if os.environ.get("KNEEOPT_REQUIRE_SHARED_DATA") == "1":
            pytest.fail(msg)
        pytest.skip(msg)
    return d


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20140526)
