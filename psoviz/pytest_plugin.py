"""A pytest plugin for golden recordings: ``psoviz_golden`` records a run and compares it.

Installed with psoviz (a ``pytest11`` entry point), so in any project::

    def test_my_change_keeps_the_known_good_run(psoviz_golden):
        scenario = psoviz.load_scenario("scenarios/three_obstacles.yaml").with_pso(particles=30, iterations=60)
        psoviz_golden(scenario)

The first run fails, saying how to record the golden; ``pytest --psoviz-update-goldens``
(or ``PSOVIZ_UPDATE_GOLDENS=1``) records it, by default beside the test module as
``goldens/<module>/<test>.mcap``. From then on a run that parts from it fails with the
``psoviz diff`` report: the first divergence in words, then what differs by field.

This module is imported by every pytest session of an environment with psoviz in it, so
it imports nothing heavy until a test asks for the fixture.
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from pathlib import Path
from typing import Any

import pytest

__all__ = ["GoldenRecorder", "UPDATE_ENV", "UPDATE_OPTION"]

UPDATE_OPTION = "--psoviz-update-goldens"
UPDATE_ENV = "PSOVIZ_UPDATE_GOLDENS"
_UPDATED = pytest.StashKey[list]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("psoviz", "psoviz golden recordings")
    group.addoption(UPDATE_OPTION, action="store_true", default=False,
                    help=f"record psoviz goldens again instead of comparing with them (or {UPDATE_ENV}=1)")
    parser.addini("psoviz_golden_dir", default="",
                  help="directory of psoviz goldens, relative to the rootdir (default: goldens/ beside each test module)")


def pytest_configure(config: pytest.Config) -> None:
    config.stash[_UPDATED] = []


def pytest_terminal_summary(terminalreporter: Any, exitstatus: int, config: pytest.Config) -> None:
    updated = config.stash.get(_UPDATED, [])
    if updated:
        terminalreporter.write_sep("-", f"psoviz: {len(updated)} golden recording(s) written")
        for path in updated:
            terminalreporter.write_line(str(path))


def _label(text: str) -> str:
    """A test's name as a file stem: parametrize ids may hold any character.

    Where the stem is not the text itself, a short hash of the text keeps two ids that read
    alike (``[a/b]`` and ``[a b]``) apart.
    """
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip(".-")[:120] or "golden"
    if stem != text:
        stem += "-" + hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()[:8]
    return stem


class GoldenRecorder:
    """The ``psoviz_golden`` fixture: call it with a scenario to record and compare one run."""

    def __init__(self, request: pytest.FixtureRequest, update: bool, tmp_dir: Path):
        self._request = request
        self.update = update
        self._tmp_dir = tmp_dir

    def path_for(self, name: str | None = None) -> Path:
        """Where the golden of this test (and ``name``, for a test with several) is kept."""
        node = self._request.node
        test = node.nodeid.split("::", 1)[-1].replace("::", ".")  # Class.test[params]: unique in its module
        stem = _label(test if name is None else f"{test}.{name}")
        configured = self._request.config.getini("psoviz_golden_dir")
        module = Path(str(node.path))
        base = Path(self._request.config.rootpath, configured) if configured else module.parent / "goldens"
        return base / _label(module.stem) / f"{stem}.mcap"

    def __call__(
        self, scenario: Any, *, seed: int | None = None, name: str | None = None,
        golden: str | os.PathLike[str] | None = None, rtol: float | None = None, atol: float | None = None,
    ) -> Any:
        """Run ``scenario`` (at ``seed``), record it, and compare it with the golden; the Result.

        ``golden`` overrides where the golden is (:meth:`path_for` by default). In update mode
        the golden is written instead (atomically) and nothing is compared.
        """
        __tracebackhide__ = True
        from .testing import GOLDEN_COMPRESSION, assert_recordings_match, record_mcap

        target = Path(golden) if golden is not None else self.path_for(name)
        if self.update:
            target.parent.mkdir(parents=True, exist_ok=True)
            handle, partial = tempfile.mkstemp(dir=target.parent, prefix=f".{target.stem}-", suffix=".mcap")
            os.close(handle)
            try:
                result = record_mcap(scenario, partial, seed=seed, compression=GOLDEN_COMPRESSION)
                if result.interrupted:  # a golden of half a run would fail every later comparison
                    raise KeyboardInterrupt
                os.replace(partial, target)
            finally:
                Path(partial).unlink(missing_ok=True)
            self._request.config.stash[_UPDATED].append(target)
            return result
        if not target.exists():
            pytest.fail(f"no psoviz golden {target}; record it with: pytest {UPDATE_OPTION}", pytrace=False)
        fresh = self._tmp_dir / target.name
        result = record_mcap(scenario, fresh, seed=seed, compression=GOLDEN_COMPRESSION)
        tolerances = {k: v for k, v in (("rtol", rtol), ("atol", atol)) if v is not None}
        hint = f"If this change of behaviour is intended, record the golden again: pytest {UPDATE_OPTION}"
        assert_recordings_match(target, fresh, hint=hint, **tolerances)
        return result


@pytest.fixture
def psoviz_golden(request: pytest.FixtureRequest, tmp_path: Path) -> GoldenRecorder:
    """Record a run and compare it with its golden recording (see :mod:`psoviz.pytest_plugin`)."""
    update = request.config.getoption(UPDATE_OPTION) or os.environ.get(UPDATE_ENV, "") not in ("", "0")
    return GoldenRecorder(request, update, tmp_path)
