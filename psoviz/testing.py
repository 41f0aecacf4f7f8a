"""Regression testing with recordings: an assertion for your tests, and psoviz's goldens.

In your own tests::

    import psoviz
    from psoviz.testing import assert_recordings_match, record_mcap

    def test_my_planner_change_keeps_the_run(tmp_path):
        scenario = psoviz.load_scenario("scenarios/three_obstacles.yaml").with_pso(particles=30, iterations=60)
        record_mcap(scenario, tmp_path / "run.mcap")
        assert_recordings_match("recordings/golden/three_obstacles.mcap", tmp_path / "run.mcap")

On a mismatch the AssertionError's message is the ``psoviz diff`` report: the
first divergence in words, then what differs by field.

psoviz's own goldens (``recordings/golden/``, a source checkout only) are the
paper's four scenarios at :data:`GOLDEN_PSO`; after an intended change of the
algorithm, regenerate them with one command::

    python -m psoviz.testing regenerate

See docs/regression-testing.md.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any, Iterable, Sequence

from .formats import diff_recordings
from .formats.compare import DEFAULT_ATOL, DEFAULT_RTOL, DiffReport
from .errors import InputError

__all__ = [
    "GOLDEN_DIR",
    "GOLDEN_PSO",
    "GOLDEN_SCENARIOS",
    "REGENERATE_COMMAND",
    "assert_matches_golden",
    "assert_recordings_match",
    "golden_path",
    "golden_scenario",
    "record_mcap",
    "regenerate_goldens",
]

SOURCE_ROOT = Path(__file__).resolve().parent.parent  # the checkout, for an editable install
GOLDEN_DIR = SOURCE_ROOT / "recordings" / "golden"
SCENARIO_DIR = SOURCE_ROOT / "scenarios"
GOLDEN_SCENARIOS = ("no_obstacle", "one_obstacle", "two_obstacles", "three_obstacles")  # the paper's four
GOLDEN_PSO: dict[str, Any] = {"particles": 30, "iterations": 60}  # small: ~1.1 MB per golden
GOLDEN_COMPRESSION = "zstd"  # ~15 % smaller than lz4 on float64 swarms
REGENERATE_COMMAND = "python -m psoviz.testing regenerate"


def assert_recordings_match(
    a: str | os.PathLike[str], b: str | os.PathLike[str], *, rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL, strict: bool = False, hint: str | None = None,
) -> DiffReport:
    """Fail (AssertionError) unless two recordings are equal within tolerance; the message is the diff report.

    ``a`` and ``b`` are two ``.mcap`` or two ``.rrd`` files; ``rtol``, ``atol`` and ``strict``
    mean what they mean for ``psoviz diff``. ``hint`` is appended to the message (e.g. how
    to regenerate a golden). Returns the report when they match. A missing or corrupt file
    raises :class:`~psoviz.errors.RecordingError`, not AssertionError.
    """
    __tracebackhide__ = True  # pytest shows the caller's line, not this one
    report = diff_recordings(Path(a), Path(b), rtol=rtol, atol=atol, strict=strict)
    if not report.equal:
        message = "recordings differ\n" + report.text()
        if hint:
            message += "\n" + hint
        raise AssertionError(message)
    return report


def record_mcap(
    scenario: Any, path: str | os.PathLike[str], *, seed: int | None = None, record_every: int = 1,
    compression: str = "lz4", observers: Iterable[Any] = (),
) -> Any:
    """Run :func:`psoviz.plan` on ``scenario`` recording to the MCAP file ``path``; the Result.

    ``observers`` run before the recorder on every iteration.
    """
    from .planner import plan
    from .formats.mcap.recorder import McapRecorder

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    recorder = McapRecorder(path, record_every=record_every, compression=compression)
    return plan(scenario, seed=seed, observers=[*observers, recorder])


def golden_scenario(name: str, scenarios_dir: str | os.PathLike[str] = SCENARIO_DIR, **pso_changes: Any) -> Any:
    """The scenario a golden records: ``scenarios/<name>.yaml`` at :data:`GOLDEN_PSO`, then ``pso_changes``."""
    from .scenario_yaml import load_scenario

    path = Path(scenarios_dir) / f"{name}.yaml"
    if not path.exists():
        raise InputError(f"{path}: no such scenario (the goldens need a source checkout of psoviz)")
    return load_scenario(path).with_pso(**{**GOLDEN_PSO, **pso_changes})


def golden_path(name: str, golden_dir: str | os.PathLike[str] = GOLDEN_DIR) -> Path:
    return Path(golden_dir) / f"{name}.mcap"


def regenerate_goldens(
    golden_dir: str | os.PathLike[str] = GOLDEN_DIR, names: Sequence[str] = GOLDEN_SCENARIOS,
    scenarios_dir: str | os.PathLike[str] = SCENARIO_DIR,
) -> list[Path]:
    """Record every golden again with the current code; the files written."""
    written = []
    for name in names:
        path = golden_path(name, golden_dir)
        record_mcap(golden_scenario(name, scenarios_dir), path, compression=GOLDEN_COMPRESSION)
        written.append(path)
    return written


def assert_matches_golden(
    name: str, work_dir: str | os.PathLike[str], *, golden_dir: str | os.PathLike[str] = GOLDEN_DIR,
    rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL, **pso_changes: Any,
) -> DiffReport:
    """Re-run golden ``name`` into ``work_dir`` and compare it with the stored golden.

    ``pso_changes`` alter the run (tests use it to check that a changed parameter is caught).
    On a mismatch the AssertionError shows the diff report and the command that regenerates
    the goldens.
    """
    __tracebackhide__ = True
    golden = golden_path(name, golden_dir)
    if not golden.exists():
        raise AssertionError(f"no golden recording {golden}; record the goldens with: {REGENERATE_COMMAND}")
    fresh = Path(work_dir) / f"{name}.mcap"
    record_mcap(golden_scenario(name, **pso_changes), fresh, compression=GOLDEN_COMPRESSION)
    hint = (f"If this change of behaviour is intended, regenerate the goldens and commit them:\n"
            f"    {REGENERATE_COMMAND}")
    return assert_recordings_match(golden, fresh, rtol=rtol, atol=atol, hint=hint)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m psoviz.testing regenerate [--out DIR] [NAME ...]``."""
    parser = argparse.ArgumentParser(prog="python -m psoviz.testing", description="psoviz's golden recordings")
    commands = parser.add_subparsers(dest="command", required=True)
    regenerate = commands.add_parser("regenerate", help="record the goldens again with the current code")
    regenerate.add_argument("names", nargs="*", default=list(GOLDEN_SCENARIOS), metavar="NAME",
                            help=f"scenarios (default: {' '.join(GOLDEN_SCENARIOS)})")
    regenerate.add_argument("--out", type=Path, default=GOLDEN_DIR, help=f"directory (default: {GOLDEN_DIR})")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.names) - set(GOLDEN_SCENARIOS))
    if unknown:
        parser.error(f"not a golden: {', '.join(unknown)} (goldens: {', '.join(GOLDEN_SCENARIOS)})")
    from .errors import PsovizError

    try:
        for path in regenerate_goldens(args.out, args.names):
            print(f"{path}  {path.stat().st_size / 1e6:.2f} MB")
    except PsovizError as exc:
        print(f"psoviz: error: {exc}", file=sys.stderr)
        return exc.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
