"""Shared test setup: Rerun's analytics off, paths to the shipped scenarios."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# Set before anything imports rerun, in this process and in every subprocess a test starts.
os.environ.setdefault("RERUN_TELEMETRY_ENABLED", "false")
os.environ.setdefault("RUST_LOG", "error")

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
PAPER_SCENARIOS = ("no_obstacle", "one_obstacle", "two_obstacles", "three_obstacles")


@pytest.fixture
def scenarios_dir() -> Path:
    return SCENARIOS
