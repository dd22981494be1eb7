"""Shared fixtures. Importing usdwear first registers the schema before any stage opens."""

from __future__ import annotations

from pathlib import Path

import pytest

import usdwear  # noqa: F401  (registers the WearAPI schema plugin)

REPO_ROOT = Path(__file__).resolve().parents[1]
SAMPLE_STAGES = REPO_ROOT / "sample_stages"
TEST_DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture
def repo_root() -> Path:
    return REPO_ROOT
