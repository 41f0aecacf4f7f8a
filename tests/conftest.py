"""Shared test setup: Rerun's analytics off (the one place that does it), the renderer fixture, the slow marker."""

from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path

import pytest


def _rerun_analytics_off() -> None:
    """Rerun's analytics off for this test run and every process it starts, without touching ~/.config.

    Rerun 0.41 reads its opt-out from $XDG_CONFIG_HOME/rerun/analytics.json; `rerun analytics
    disable` writes it. (RERUN_TELEMETRY_ENABLED only governs its tracing.)
    """
    config = Path(tempfile.mkdtemp(prefix="psoviz-test-config-"))
    os.environ["XDG_CONFIG_HOME"] = str(config)
    from psoviz.render import rerun_command

    subprocess.run(rerun_command() + ["analytics", "disable"], capture_output=True, timeout=60, check=True)


_rerun_analytics_off()
os.environ.setdefault("RERUN_TELEMETRY_ENABLED", "false")
os.environ.setdefault("RUST_LOG", "error")

from helpers import SCENARIOS  # noqa: E402  (after the analytics are off: helpers imports psoviz)


@pytest.fixture
def scenarios_dir() -> Path:
    return SCENARIOS


@pytest.fixture(scope="session")
def renderer() -> None:
    """The headless viewer works here, or the test is skipped saying why.

    Only a missing graphics adapter skips, and not under PSOVIZ_REQUIRE_RENDER=1 (CI), where
    it fails: any other render failure is a failure.
    """
    from psoviz.render import NoAdapterError, check_renderer

    try:
        check_renderer()
    except NoAdapterError as exc:
        if os.environ.get("PSOVIZ_REQUIRE_RENDER") == "1":
            pytest.fail(f"PSOVIZ_REQUIRE_RENDER=1 but {exc}")
        pytest.skip(f"no headless renderer on this machine: {exc}")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Every test that needs the headless viewer is slow (about a second a figure)."""
    for item in items:
        if "renderer" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def small_rrd(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small .rrd of one_obstacle (10 particles, 5 iterations), written by `psoviz run`."""
    from click.testing import CliRunner

    from psoviz.cli import main

    out = tmp_path_factory.mktemp("small-rrd")
    result = CliRunner().invoke(main, ["run", str(SCENARIOS / "one_obstacle.yaml"), "--particles", "10",
                                       "--iterations", "5", "--out", str(out), "--no-mcap", "-q"])
    assert result.exit_code == 0, result.output
    return out / "one_obstacle.rrd"
