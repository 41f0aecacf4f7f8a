"""``psoviz compare``: optimizers side by side on one scenario, and a parent beside its fork.

Example::

    outcome = compare_optimizers("scenarios/three_obstacles.yaml", ["psoviz", "paper"], seeds=[0, 1, 2],
                                 out_dir=Path("comparison"))
    outcome.recording        # comparison/three_obstacles-compare.rrd: the first seed's runs, side by side
    outcome.rows[0]          # {"optimizer": "psoviz", "median_gap_percent": ..., ...}

    compare_recordings("parent.mcap", "fork.mcap", Path("fork-view.rrd"))   # psoviz diff --view

Every optimizer runs every seed; each run is recorded in its own MCAP
(``<stem>-<optimizer>-seed<S>.mcap``), and the first seed's runs go into one comparison
recording (``<stem>-compare.rrd``, :mod:`psoviz.formats.rrd.comparison`), where each
optimizer has its own entity subtree. Only the first seed: the recording is for looking at
runs side by side, the table and ``--json`` are for every seed.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from .cost import make_cost
from .errors import InputError, RecordingError
from .optimizers import names, resolve
from .outputs import check_outputs, file_stem
from .planner import Observer, Result, RunInfo, plan, versions
from .reference import reachable_optimum
from .scenario import Scenario
from .scenario_yaml import load_scenario

__all__ = ["ComparisonOutcome", "ContenderRun", "compare_optimizers", "compare_recordings", "fork_point",
           "table", "parse_optimizers", "summarize"]

def parse_optimizers(text: str) -> list[str]:
    """``"psoviz,paper"`` -> the names, checked: known, installed, each once."""
    chosen = [part.strip() for part in str(text).split(",")]
    if not chosen or any(not n for n in chosen):
        raise InputError(f"--optimizers: expected names separated by commas like psoviz,paper, got {text!r}")
    known = names()  # the built-in ones and any registered
    for name in chosen:
        if name not in known:
            raise InputError(f"--optimizers: unknown optimizer {name!r}: expected one of {', '.join(known)}")
        resolve(name, "--optimizers")  # made once here: a missing package is said before anything runs
    if len(set(chosen)) != len(chosen):
        twice = next(n for n in chosen if chosen.count(n) > 1)
        raise InputError(f"--optimizers: {twice!r} given twice")
    return chosen



@dataclass(frozen=True)
class ContenderRun:
    """One optimizer's run on one seed, and where it was recorded."""

    optimizer: str
    seed: int
    result: Result
    mcap: Path | None

    @property
    def seconds_per_iteration(self) -> float:
        """Wall time per iteration, recording included (the recorders run in the loop)."""
        return self.result.seconds / max(1, self.result.iterations)


@dataclass(frozen=True)
class ComparisonOutcome:
    """Every run, the table's rows (one per optimizer) and the files written."""

    scenario: str
    optimizers: list[str]
    seeds: list[int]
    runs: list[ContenderRun]
    rows: list[dict[str, Any]]
    recording: Path | None
    mcaps: list[Path] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """The outcome as JSON-ready data: ``psoviz compare --json``."""
        return {
            "scenario": self.scenario, "optimizers": self.optimizers, "seeds": self.seeds,
            "summary": self.rows,
            "runs": [{"optimizer": r.optimizer, **_run_row(r), "mcap": str(r.mcap) if r.mcap else None}
                     for r in self.runs],
            "recording": str(self.recording) if self.recording else None,
        }


def _median(values: Sequence[float]) -> float | None:
    return float(statistics.median(values)) if values else None


def _run_row(run: ContenderRun) -> dict[str, Any]:
    summary = run.result.to_dict()
    return {key: summary[key] for key in ("seed", "iterations", "stop_reason", "path_length", "optimal_length",
                                          "gap_percent", "collision_free", "first_feasible_iteration",
                                          "seconds")} | {"seconds_per_iteration": run.seconds_per_iteration}


def summarize(runs: Sequence[ContenderRun], optimizers: Sequence[str]) -> list[dict[str, Any]]:
    """Per optimizer: runs, collision-free runs, median gap (of the collision-free runs), median
    iterations to the first collision-free global best (of the runs that had one), median
    seconds per iteration and median path length."""
    rows = []
    for name in optimizers:
        mine = [r for r in runs if r.optimizer == name]
        free = [r for r in mine if r.result.collision_free]
        feasible = [r.result.first_feasible_iteration for r in mine if r.result.first_feasible_iteration is not None]
        rows.append({
            "optimizer": name,
            "runs": len(mine),
            "collision_free": len(free),
            "median_gap_percent": _median([r.result.gap_percent for r in free]),
            "median_length": _median([r.result.path_length for r in free]),
            "median_first_feasible_iteration": _median(feasible),
            "median_seconds_per_iteration": _median([r.seconds_per_iteration for r in mine]),
        })
    return rows


def _files(out_dir: Path, stem: str, optimizers: Sequence[str], seeds: Sequence[int]) -> tuple[Path, dict]:
    rrd = out_dir / f"{stem}-compare.rrd"
    mcaps = {(o, s): out_dir / f"{stem}-{o}-seed{s}.mcap" for o in optimizers for s in seeds}
    check_outputs([rrd, *mcaps.values()])
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RecordingError(f"{out_dir}: cannot create the output directory ({exc.strerror})") from None
    return rrd, mcaps


def compare_optimizers(
    scenario: str | Path | Scenario,
    optimizers: Sequence[str],
    seeds: Sequence[int] = (0,),
    out_dir: Path = Path("comparison"),
    *,
    overrides: Mapping[str, Any] | None = None,
    progress: Callable[[ContenderRun, int, int], Any] | None = None,
    record_every: int = 1,
) -> ComparisonOutcome:
    """Run every optimizer on every seed of ``scenario``; record; tabulate (see the module's docstring).

    ``overrides``: PSO settings for every run (None values ignored, e.g. ``{"iterations": 100}``).
    ``progress`` is called after each run with (the run, runs done, runs in all).
    ``record_every``: the swarm every N-th iteration in both recordings (first and last always).
    """
    from .formats.mcap.recorder import McapRecorder
    from .formats.rrd.comparison import ComparisonRecorder

    problem = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    problem = problem.with_pso(**dict(overrides or {}))
    optimizers = list(optimizers)
    if not optimizers:
        raise InputError("--optimizers: expected at least one optimizer")
    seeds = list(seeds)
    if not seeds:
        raise InputError("--seeds: expected at least one seed")
    twice = [seed for i, seed in enumerate(seeds) if seed in seeds[:i]]
    if twice:
        raise InputError(f"--seeds: seed {twice[0]} given twice")
    optimum = reachable_optimum(problem)
    rrd, mcaps = _files(Path(out_dir), file_stem(problem.name), optimizers, seeds)
    scene = RunInfo(scenario=problem.with_pso(seed=seeds[0]), seed=seeds[0], optimum=optimum,
                    cost=make_cost(problem), versions=versions())
    runs: list[ContenderRun] = []
    total = len(optimizers) * len(seeds)
    with ComparisonRecorder(rrd, scene, title=f"{problem.name}: {', '.join(optimizers)} (seed {seeds[0]})") as view:
        for seed in seeds:
            for name in optimizers:
                sinks: list[Observer] = [McapRecorder(mcaps[name, seed], record_every=record_every)]
                if seed == seeds[0]:
                    sinks.append(view.contender(name, record_every=record_every))
                run = ContenderRun(name, seed, plan(problem, seed=seed, observers=sinks, optimum=optimum, optimizer=name), mcaps[name, seed])
                runs.append(run)
                if progress is not None:
                    progress(run, len(runs), total)
                if run.result.interrupted:
                    break
            if runs and runs[-1].result.interrupted:
                break
    if runs[-1].result.interrupted:  # Ctrl-C: the files so far are whole, the interrupted run marked so
        raise KeyboardInterrupt
    return ComparisonOutcome(scenario=problem.name, optimizers=optimizers, seeds=seeds, runs=runs,
                             rows=summarize(runs, optimizers), recording=rrd, mcaps=list(mcaps.values()))




def fork_point(a: Path, b: Path, report: Any = None) -> tuple[int | None, str]:
    """Where two recordings part, and why: the fork's recorded iteration and changes (``psoviz
    resume`` writes them into the fork), else their first divergence (``report``, the
    :class:`~psoviz.formats.compare.DiffReport` of the two, computed if not given)."""
    from .formats.mcap.diff import diff_mcap
    from .formats.mcap.reader import McapRecording
    from .formats.mcap.schema import MCAP_RESUME_METADATA

    for path, other in ((b, a), (a, b)):
        with McapRecording(path) as recording:
            lineage = recording.metadata(MCAP_RESUME_METADATA)
        at = str(lineage.get("iteration", ""))
        # Only a lineage that names the other file: a fork of some other run parts from this one elsewhere.
        if at.isascii() and at.isdigit() and lineage.get("parent_file") == Path(other).name:
            changes = lineage.get("changes", "")
            return int(at), f"resumed at {at}" + (f" with {changes}" if changes not in ("", "{}") else "")
    report = report if report is not None else diff_mcap(a, b)
    if report.first is None or report.first.iteration is None:
        return None, ""
    return report.first.iteration, f"first divergence: {report.first.describe()}"


def compare_recordings(a: str | Path, b: str | Path, out: str | Path, *, fork_at: int | None = None,
                       report: Any = None) -> Path:
    """One comparison recording of two MCAP runs (a parent and its fork): both curves, both
    swarms, the fork's iteration marked (``fork_at``, else :func:`fork_point`; ``report``: the
    two files' diff, if already made). The contenders are named after the files' stems."""
    from .formats.mcap.reader import McapRecording
    from .formats.mcap.replay import replay, run_info
    from .formats.rrd.comparison import ComparisonRecorder, contender_name

    a, b, out = Path(a), Path(b), Path(out)
    if out.suffix.lower() != ".rrd":
        raise InputError(f"--view: expected a .rrd file to write, got {out.name}")
    check_outputs([out])
    names = [contender_name(a.stem), contender_name(b.stem)]
    if names[0] == names[1]:  # the same name in two directories: the directories tell them apart
        names = [contender_name(f"{p.parent.name}-{p.stem}") for p in (a, b)]
    if names[0] == names[1]:
        names = [f"a-{names[0]}", f"b-{names[1]}"]
    with McapRecording(a) as parent:
        scene = run_info(parent)
    at, why = (fork_at, "given") if fork_at is not None else fork_point(a, b, report)
    with ComparisonRecorder(out, scene, title=f"{a.name} | {b.name}") as view:
        replay(a, [view.contender(names[0])])
        replay(b, [view.contender(names[1])])
        if at is not None:
            view.mark_fork(at, why)
    return out


def _cell(value: float | None, digits: int) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def table(outcome: ComparisonOutcome) -> str:
    """The table ``psoviz compare`` prints: one row per optimizer, then the files."""
    from .text import printable

    header = (f"{'optimizer':16} {'collision-free':>14} {'median gap %':>12} {'1st feasible it':>15} "
              f"{'ms / iteration':>14}")
    lines = [f"{printable(outcome.scenario)}: {len(outcome.optimizers)} optimizer(s) x {len(outcome.seeds)} seed(s)",
             header, "-" * len(header)]
    for row in outcome.rows:
        seconds = row["median_seconds_per_iteration"]
        lines.append(
            f"{row['optimizer']:16} {row['collision_free']:>9}/{row['runs']:<4} "
            f"{_cell(row['median_gap_percent'], 3):>12} {_cell(row['median_first_feasible_iteration'], 0):>15} "
            f"{_cell(seconds * 1000 if seconds is not None else None, 2):>14}"
        )
    lines.append("medians over the seeds; gap and length of the collision-free runs; time per iteration "
                 "is wall time with recording, on this machine")
    if outcome.recording is not None:
        lines.append(f"recording  {printable(str(outcome.recording))} (seed {outcome.seeds[0]})")
    mcap_dir = outcome.mcaps[0].parent if outcome.mcaps else None
    if mcap_dir is not None:
        lines.append(f"recordings {len(outcome.mcaps)} x .mcap in {printable(str(mcap_dir))} "
                     "(<scenario>-<optimizer>-seed<S>.mcap)")
    return "\n".join(lines)
