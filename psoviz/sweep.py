"""Many runs over scenarios x population sizes x seeds, on any executor.

Each run is a pure function of (scenario, particles, seed), so the rows are the
same whichever executor ran them (only the ``seconds`` column differs); rows
are returned in job order, not in completion order.
"""

from __future__ import annotations

import io
import csv
import json
import math
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from .outputs import write_atomically
from .errors import InputError
from .planner import plan
from .reference import Optimum, optimum_for
from .scenario import Scenario

__all__ = ["Job", "parse_int_list", "parse_seeds", "run_job", "sweep", "summarize", "write_csv", "write_json", "plot_gaps"]

ROW_FIELDS = (  # what a sweep keeps of each run's summary (Result.to_dict), in the CSV's order
    "scenario", "particles", "seed", "iterations", "stop_reason", "collision_free", "path_length",
    "optimal_length", "gap_percent", "first_feasible_iteration", "seconds",
)


@dataclass(frozen=True)
class Job:
    """One run of a sweep."""

    scenario: Scenario
    particles: int
    seed: int
    optimum: Optimum


def parse_int_list(text: str, what: str) -> list[int]:
    """``"100,50,20"`` -> [100, 50, 20]."""
    try:
        values = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise InputError(f"{what}: expected whole numbers separated by commas, got {text!r}") from None
    if not values or min(values) < 1:
        raise InputError(f"{what}: expected positive whole numbers, got {text!r}")
    return values


def parse_seeds(text: str) -> list[int]:
    """``"0-19"``, ``"3,5,8"`` or ``"0-4,10"`` -> the seeds in order."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                lo, hi = (int(x) for x in part.split("-", 1))
                if hi < lo:
                    raise ValueError
                seeds.extend(range(lo, hi + 1))
            elif part:
                seeds.append(int(part))
        except ValueError:
            raise InputError(f"--seeds: expected a range like 0-19 or a list like 1,2,5, got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise InputError(f"--seeds: expected non-negative seeds, got {text!r}")
    return seeds


def run_job(job: Job) -> dict[str, Any]:
    """Run one job and keep its figures (no per-iteration recording)."""
    scenario = job.scenario.with_pso(particles=job.particles)
    summary = plan(scenario, seed=job.seed, optimum=job.optimum).to_dict(json_safe=False)
    return {key: summary[key] for key in ROW_FIELDS}


def make_jobs(
    scenarios: Sequence[Scenario], particles: Sequence[int], seeds: Sequence[int], iterations: int | None = None
) -> list[Job]:
    jobs = []
    for scenario in scenarios:
        scenario = scenario.with_pso(iterations=iterations)
        optimum = optimum_for(scenario)  # once per scenario, shared by its runs
        jobs.extend(Job(scenario, n, seed, optimum) for n in particles for seed in seeds)
    return jobs


def sweep(
    jobs: Sequence[Job],
    *,
    workers: int | None = None,
    dask_address: str | None = None,
    executor: Executor | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every job; rows come back in job order.

    By default a process pool of ``workers`` (the machine's cores); with
    ``dask_address`` the jobs go to that Dask scheduler; ``workers=1`` runs in
    this process; any ``concurrent.futures.Executor`` may be passed.
    """
    rows: list[dict[str, Any] | None] = [None] * len(jobs)

    def done(index: int, row: dict[str, Any]) -> None:
        rows[index] = row
        if progress is not None:
            progress(row)

    if dask_address is not None:
        _run_on_dask(jobs, dask_address, done)
    elif executor is not None:
        _run_on_executor(executor, jobs, done)
    elif workers == 1:
        for index, job in enumerate(jobs):
            done(index, run_job(job))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            _run_on_executor(pool, jobs, done)
    return [row for row in rows if row is not None]


def _run_on_executor(pool: Executor, jobs: Sequence[Job], done: Callable[[int, dict], None]) -> None:
    futures = {pool.submit(run_job, job): i for i, job in enumerate(jobs)}
    for future in as_completed(futures):
        done(futures[future], future.result())


def _run_on_dask(jobs: Sequence[Job], address: str, done: Callable[[int, dict], None]) -> None:
    try:
        from dask.distributed import Client, as_completed as dask_completed
    except ImportError:
        raise InputError("--dask needs dask.distributed: pip install 'psoviz[dask]'") from None
    try:
        client = Client(address, timeout="10s")
    except OSError as exc:
        raise InputError(f"--dask {address}: cannot reach the scheduler ({exc})") from None
    with client:
        futures = client.map(run_job, jobs, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for future in dask_completed(futures):
            done(index[future.key], future.result())


def _median_iqr(values: Iterable[float]) -> tuple[float, float]:
    data = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if data.size == 0:
        return float("nan"), float("nan")
    q1, median, q3 = np.percentile(data, [25, 50, 75])
    return float(median), float(q3 - q1)


def summarize(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (scenario, particles): success rate, median and IQR of length and gap, and times."""
    groups: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["scenario"], row["particles"]), []).append(row)
    table = []
    for (name, particles), group in groups.items():
        free = [r for r in group if r["collision_free"]]
        length, length_iqr = _median_iqr(r["path_length"] for r in free)
        gap, gap_iqr = _median_iqr(r["gap_percent"] for r in free)
        first, _ = _median_iqr(r["first_feasible_iteration"] for r in group)
        seconds, _ = _median_iqr(r["seconds"] for r in group)
        table.append({
            "scenario": name, "particles": particles, "runs": len(group), "collision_free": len(free),
            "success_rate": len(free) / len(group), "optimal_length": group[0]["optimal_length"],
            "median_length": length, "iqr_length": length_iqr, "median_gap_percent": gap,
            "iqr_gap_percent": gap_iqr, "median_first_feasible_iteration": first, "median_seconds": seconds,
        })
    return table


def write_csv(rows: Sequence[dict[str, Any]], path: Path) -> None:
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=ROW_FIELDS)
    writer.writeheader()
    writer.writerows(rows)
    write_atomically(path, text.getvalue().encode("utf-8"))


def _plain(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else value


def write_json(rows: Sequence[dict[str, Any]], summary: Sequence[dict[str, Any]], path: Path) -> None:
    data = {
        "runs": [{k: _plain(v) for k, v in r.items()} for r in rows],
        "summary": [{k: _plain(v) for k, v in r.items()} for r in summary],
    }
    write_atomically(path, (json.dumps(data, indent=1) + "\n").encode("utf-8"))


def plot_gaps(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Gap % against population size, one line per scenario, the seeds' spread as a band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(8, 5), dpi=120)
    for name in dict.fromkeys(r["scenario"] for r in rows):
        sizes = sorted({r["particles"] for r in rows if r["scenario"] == name})
        stats = []
        for n in sizes:
            gaps = [r["gap_percent"] for r in rows if r["scenario"] == name and r["particles"] == n
                    and r["collision_free"]]
            stats.append(np.percentile(gaps, [25, 50, 75]) if gaps else [np.nan] * 3)
        q1, median, q3 = np.array(stats).T
        (line,) = axes.plot(sizes, median, marker="o", label=name)
        axes.fill_between(sizes, q1, q3, color=line.get_color(), alpha=0.2)
    axes.set_xscale("log")
    axes.set_yscale("symlog", linthresh=0.01)
    axes.set_ylim(bottom=0)  # a gap is never negative; symlog would leave room below zero
    axes.set_xlabel("particles")
    axes.set_ylabel("gap to the exact optimum (%)")
    axes.set_title("Median gap over seeds (band: interquartile range)")
    axes.grid(True, which="both", alpha=0.3)
    axes.legend()
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)
