"""The ``psoviz`` command line: a thin layer over the Python API.

Every error a user can cause ends as one line on stderr and an exit code:
0 ok, 1 recordings differ (diff), 2 bad input, 3 no collision-free path,
130 interrupted.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import click

from ._version import __version__
from .errors import InputError, NoPathError, PsovizError
from .interrupts import EXIT_INTERRUPTED
from .optimizers.registry import BUILTIN_NAMES as OPTIMIZERS
from .text import printable


# Existence (and being a file) is checked by the loader, whose message names the file the psoviz way.
scenario_file = click.Path(path_type=Path)


def _directory(ctx: click.Context, param: click.Parameter, value: Path | None) -> Path | None:
    """An output directory option: refused in psoviz's one line when it names a file."""
    if value is not None and value.exists() and not value.is_dir():
        raise InputError(f"{value}: {param.opts[0]} expects a directory, and this is a file")
    return value


class PsovizGroup(click.Group):
    """Maps psoviz errors to one line and their exit code, without a traceback.

    Click's own usage errors (a bad option value, an unknown option, a missing argument) are
    said the same way: ``psoviz: error: ...`` on one line, exit 2, instead of click's usage
    block and ``Error: ...``. They are caught where the group parses and invokes, not around
    click's ``main``, which keeps its own handling of Ctrl-C (see psoviz.launch).
    """

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        try:
            return super().parse_args(ctx, args)
        except click.ClickException as exc:  # e.g. `psoviz --bogus`
            click.echo(f"psoviz: error: {printable(_click_message(exc))}", err=True)
            ctx.exit(exc.exit_code)

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except click.ClickException as exc:  # a subcommand's usage error, or an unknown command
            click.echo(f"psoviz: error: {printable(_click_message(exc))}", err=True)
            ctx.exit(exc.exit_code)
        except PsovizError as exc:
            click.echo(f"psoviz: error: {printable(str(exc))}", err=True)
            ctx.exit(exc.exit_code)
        except OSError as exc:  # a file psoviz was asked to read or write, e.g. an --out it cannot create
            where = f"{exc.filename}: " if exc.filename else ""
            click.echo(f"psoviz: error: {printable(f'{where}{exc.strerror or exc}')}", err=True)
            ctx.exit(2)
        except KeyboardInterrupt:  # click would say "Aborted!" and exit 1
            click.echo("psoviz: interrupted", err=True)
            ctx.exit(EXIT_INTERRUPTED)


def _click_message(exc: click.ClickException) -> str:
    """Click's message on one line, with where to read more for a usage error."""
    message = " ".join(exc.format_message().split())
    ctx = getattr(exc, "ctx", None)
    if isinstance(exc, click.UsageError) and ctx is not None:
        message += f" (see: {ctx.command_path} --help)"
    return message


@click.group(cls=PsovizGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="psoviz")
def main() -> None:
    """psoviz: plan paths with PSO, record every iteration, inspect and diff runs."""


class _Progress:
    """A progress bar on stderr, for terminals only."""

    def __init__(self) -> None:
        self.bar: Any = None
        self.done = 0

    def open(self, run: Any) -> None:
        self.bar = click.progressbar(
            length=run.scenario.pso.iterations, label=printable(run.scenario.name), file=sys.stderr, show_pos=True,
            item_show_func=lambda cost: f"gbest {cost:.4f}" if cost is not None else "",
        )
        self.bar.__enter__()

    def write(self, state: Any) -> None:
        step = state.iteration - self.done
        self.done = state.iteration
        self.bar.update(step, state.gbest_cost)

    def close(self, result: Any) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None


def _number(value: float, digits: int = 4) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _summary(result: Any, recordings: list[Path]) -> str:
    s = result.scenario
    optimum = result.optimum
    lines = [
        f"{printable(s.name)}: seed {result.seed}, {s.pso.particles} particles, {s.pso.waypoints} waypoints, mode {s.pso.mode}"
        + ("" if result.optimizer["name"] == "psoviz" else f", optimizer {printable(result.optimizer['name'])}"),
        f"  path length     {_number(result.path_length)}",
        f"  exact optimum   {_number(optimum.length)} ({optimum.method})",
        f"  gap             {_number(result.gap_percent, 3)} %",
        f"  collision-free  {'yes' if result.collision_free else 'NO'}",
        f"  smoothness      {_number(result.smoothness)}   clearance {_number(result.clearance)}",
    ]
    if result.interrupted:
        lines.append(f"  iterations      interrupted at iteration {result.iterations}")
    else:
        lines.append(f"  iterations      {result.iterations} ({result.stop_reason})")
    lines.append(f"  time            {result.seconds:.2f} s")
    for path in recordings:
        lines.append(f"  recording       {printable(str(path))}")
    return "\n".join(lines)


@main.command()
@click.argument("scenario", type=scenario_file)
@click.option("--seed", type=click.IntRange(min=0, max=2**63 - 1), help="Override the scenario's pso.seed.")
@click.option("--particles", type=click.IntRange(min=1), help="Override pso.particles.")
@click.option("--iterations", type=click.IntRange(min=1), help="Override pso.iterations.")
@click.option("--waypoints", type=click.IntRange(min=1), help="Override pso.waypoints.")
@click.option("--mode", type=click.Choice(["continuous", "cells"]), help="Override pso.mode.")
@click.option("--optimizer", type=click.Choice(OPTIMIZERS), default="psoviz", show_default=True,
              help="Who moves the swarm: psoviz's planner, the paper's single swarm, or pyswarms' global/local "
                   "best PSO (needs psoviz[pyswarms]); the same path cost and recordings for all.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override any scenario field by its path, checked as the file is (pso.c1=1.7, robot.clearance=0.1, "
                   "obstacles[0].size=[2, 1]); repeatable.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), callback=_directory, default=Path("recordings"),
              show_default=True, help="Directory for the recordings.")
@click.option("--no-rrd", is_flag=True, help="Do not write the Rerun recording.")
@click.option("--no-mcap", is_flag=True, help="Do not write the MCAP log.")
@click.option("--spawn", is_flag=True, help="Open the Rerun viewer and stream the run live.")
@click.option("--connect", metavar="URL", help="Stream to a running Rerun viewer (e.g. rerun+http://127.0.0.1:9876/proxy).")
@click.option("--record-every", type=click.IntRange(min=1, max=2**31 - 1), default=1, show_default=True,
              help="Record every Nth iteration (the first and the last always).")
@click.option("--foxglove", is_flag=True,
              help="Serve the run live to Foxglove (WebSocket, 127.0.0.1 only): waits for a client, "
                   "serves until Ctrl-C after the run. Needs psoviz[foxglove].")
@click.option("--foxglove-port", type=click.IntRange(0, 65535), default=8765, show_default=True, metavar="PORT",
              help="Port of the --foxglove server (0: a free one).")
@click.option("--foxglove-rate", type=click.FloatRange(min=0), default=10.0, show_default=True, metavar="HZ",
              help="Iterations a second at most while serving --foxglove, so the swarm is seen moving (0: no limit).")
@click.option("--render", "render_figures", is_flag=True, help="Render PNG figures of the recording at the end.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout instead of the summary.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar and no summary.")
def run(
    scenario: Path, seed: int | None, particles: int | None, iterations: int | None, waypoints: int | None,
    mode: str | None, optimizer: str, sets: tuple[str, ...], out_dir: Path, no_rrd: bool, no_mcap: bool, spawn: bool,
    connect: str | None, record_every: int, foxglove: bool, foxglove_port: int, foxglove_rate: float,
    render_figures: bool, as_json: bool, quiet: bool,
) -> None:
    """Plan a path for SCENARIO with PSO and record every iteration."""
    from .errors import UnreachableGoalError
    from .run import InterruptedBeforeFirstIteration, RecordingOptions, run_scenario

    if render_figures and no_rrd:
        raise click.UsageError("--render needs the Rerun recording (drop --no-rrd)")
    recording = RecordingOptions(out_dir=out_dir, rrd=not no_rrd, mcap=not no_mcap, spawn=spawn, connect=connect,
                                 record_every=record_every, foxglove=foxglove, foxglove_port=foxglove_port,
                                 foxglove_rate=foxglove_rate, foxglove_linger=None, foxglove_ready=_serving)
    overrides = dict(seed=seed, particles=particles, iterations=iterations, waypoints=waypoints, mode=mode)
    progress = [_Progress()] if not quiet and not as_json and sys.stderr.isatty() else []
    try:
        outcome = run_scenario(scenario, overrides=overrides, recording=recording, render_figures=render_figures,
                               observers=progress, interrupt_on_sigterm=True, sets=sets, optimizer=optimizer)
    except UnreachableGoalError as exc:
        if as_json:
            click.echo(json.dumps({"scenario": exc.scenario, "error": str(exc), "collision_free": False}))
        raise
    except InterruptedBeforeFirstIteration:
        click.echo("psoviz: interrupted before the first iteration; no recording written", err=True)
        sys.exit(EXIT_INTERRUPTED)
    for note in outcome.notes:
        click.echo(f"psoviz: note: {note}", err=True)
    _report_run(outcome, as_json, quiet)


def _serving(url: str) -> None:
    click.echo(f"psoviz: serving the run for Foxglove at {url} (Open connection > Foxglove WebSocket); "
               "it starts when a client subscribes; Ctrl-C stops serving after the run", err=True)


def _report_run(outcome: Any, as_json: bool, quiet: bool) -> None:
    """Print a run's outcome (summary or JSON) and exit with its code."""
    result = outcome.result
    if as_json:
        data = result.to_dict()
        data["recordings"] = [str(f) for f in outcome.recordings]
        data["figures"] = [str(f) for f in outcome.figures]
        click.echo(json.dumps(data))
    elif not quiet:
        click.echo(_summary(result, outcome.recordings + outcome.figures))
    if result.interrupted:
        if not as_json and quiet:
            click.echo(f"psoviz: interrupted at iteration {result.iterations}", err=True)
        sys.exit(EXIT_INTERRUPTED)
    if not result.collision_free:
        raise NoPathError(f"{result.scenario.name}: PSO found no collision-free path")


@main.command()
@click.argument("recording", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--at", "at", type=click.IntRange(min=0), required=True, help="The iteration to resume from.")
@click.option("--set", "sets", multiple=True, metavar="pso.KEY=VALUE",
              help="Change a PSO setting from that iteration on (a fork), e.g. pso.c2=2.0; repeatable.")
@click.option("--iterations", type=click.IntRange(min=1), help="Shortcut for --set pso.iterations=M.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), callback=_directory,
              help="Directory for the new recordings [default: the recording's own].")
@click.option("--no-rrd", is_flag=True, help="Do not write the Rerun recording.")
@click.option("--no-mcap", is_flag=True, help="Do not write the MCAP log.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as one JSON object.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar and no summary.")
def resume(recording: Path, at: int, sets: tuple[str, ...], iterations: int | None, out_dir: Path | None,
           no_rrd: bool, no_mcap: bool, as_json: bool, quiet: bool) -> None:
    """Continue the run recorded in a .mcap RECORDING from iteration --at, bit for bit, or fork it with --set."""
    from .interrupts import sigterm_as_interrupt
    from .resumption import parse_sets, resume_run

    changes = parse_sets(sets, recording.name)
    if iterations is not None:
        changes["iterations"] = iterations
    progress = [_Progress()] if not quiet and not as_json and sys.stderr.isatty() else []
    with sigterm_as_interrupt():
        outcome = resume_run(recording, at, changes=changes, out_dir=out_dir, rrd=not no_rrd, mcap=not no_mcap,
                             observers=progress)
    for note in outcome.notes:
        click.echo(f"psoviz: note: {printable(note)}", err=True)
    _report_run(outcome, as_json, quiet)


@main.command()
@click.argument("scenarios", nargs=-1, required=True, type=scenario_file)
def validate(scenarios: tuple[Path, ...]) -> None:
    """Check scenario files without running them (every file is checked; exit 2 if any is bad)."""
    from .errors import ScenarioError
    from .scenario_yaml import load_scenario

    failed = 0
    for path in scenarios:
        try:
            s = load_scenario(path)
        except ScenarioError as exc:
            click.echo(f"psoviz: error: {printable(str(exc))}", err=True)
            failed += 1
            continue
        click.echo(f"{printable(str(path))}: ok ({printable(s.name)}: {s.width:g} x {s.height:g}, {len(s.obstacles)} obstacles)")
    if failed:
        sys.exit(2)


@main.command()
@click.argument("scenarios", nargs=-1, required=True, type=scenario_file)
@click.option("--particles", default="100,50,20,10", show_default=True, help="Population sizes, comma-separated.")
@click.option("--seeds", default="0-19", show_default=True, help="Seeds: a range 0-19 or a list 1,2,5.")
@click.option("--iterations", type=click.IntRange(min=1), help="Override pso.iterations for every run.")
@click.option("--workers", type=click.IntRange(min=1), help="Processes (default: one per core; 1 runs in-process).")
@click.option("--dask", "dask_address", metavar="ADDRESS", help="Run on an existing Dask scheduler (tcp://host:port).")
@click.option("--out", "out_csv", type=click.Path(dir_okay=False, path_type=Path), default=Path("results.csv"),
              show_default=True, help="CSV of every run; a .json and a .png are written beside it.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar.")
def sweep(
    scenarios: tuple[Path, ...], particles: str, seeds: str, iterations: int | None, workers: int | None,
    dask_address: str | None, out_csv: Path, quiet: bool,
) -> None:
    """Run SCENARIOS over population sizes and seeds, in parallel, and tabulate the results."""
    from . import sweep as sweeping
    from .scenario_yaml import load_scenario

    sizes = sweeping.parse_int_list(particles, "--particles")
    seed_list = sweeping.parse_seeds(seeds)
    problems = [load_scenario(p) for p in scenarios]
    jobs = sweeping.make_jobs(problems, sizes, seed_list, iterations)
    show = not quiet and sys.stderr.isatty()
    bar = click.progressbar(length=len(jobs), label="sweep", file=sys.stderr, show_pos=True) if show else None
    if bar is not None:
        bar.__enter__()
    try:
        rows = sweeping.sweep(jobs, workers=workers, dask_address=dask_address,
                              progress=(lambda row: bar.update(1)) if bar is not None else None)
    finally:
        if bar is not None:
            bar.__exit__(None, None, None)
    summary = sweeping.summarize(rows)
    try:
        out_csv.parent.mkdir(parents=True, exist_ok=True)
        sweeping.write_csv(rows, out_csv)
        sweeping.write_json(rows, summary, out_csv.with_suffix(".json"))
        sweeping.plot_gaps(rows, out_csv.with_suffix(".png"))
    except OSError as exc:
        raise InputError(f"{out_csv}: cannot write the results ({exc.strerror or exc})") from None
    click.echo(_sweep_table(summary))
    click.echo(f"wrote {out_csv}, {out_csv.with_suffix('.json')}, {out_csv.with_suffix('.png')}")


def _sweep_table(summary: list[dict[str, Any]]) -> str:
    header = (f"{'scenario':18} {'particles':>9} {'free':>7} {'optimum':>8} {'median len':>10} {'IQR':>7} "
              f"{'median gap %':>12} {'IQR':>7} {'1st free it':>11} {'median s':>8}")
    lines = [header, "-" * len(header)]
    for row in summary:
        lines.append(
            f"{printable(row['scenario']):18} {row['particles']:>9} {row['collision_free']:>3}/{row['runs']:<3} "
            f"{_number(row['optimal_length'], 3):>8} {_number(row['median_length'], 3):>10} "
            f"{_number(row['iqr_length'], 3):>7} {_number(row['median_gap_percent'], 3):>12} "
            f"{_number(row['iqr_gap_percent'], 3):>7} {_number(row['median_first_feasible_iteration'], 0):>11} "
            f"{_number(row['median_seconds'], 2):>8}"
        )
    return "\n".join(lines)


@main.command()
@click.argument("scenario", type=scenario_file)
@click.option("--optimizers", default="psoviz", show_default=True, metavar="NAMES",
              help="Optimizers to compare, comma-separated (psoviz, paper, pyswarms-global, pyswarms-local).")
@click.option("--seeds", default="0", show_default=True, help="Seeds: a range 0-4 or a list 1,2,5.")
@click.option("--particles", type=click.IntRange(min=1), help="Override pso.particles for every run.")
@click.option("--iterations", type=click.IntRange(min=1), help="Override pso.iterations for every run.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), callback=_directory, default=Path("comparison"),
              show_default=True, help="Directory for the comparison .rrd and one .mcap per optimizer and seed.")
@click.option("--record-every", type=click.IntRange(min=1, max=2**31 - 1), default=1, show_default=True,
              help="Record the swarm every N iterations (first and last always): smaller files.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout instead of the table.")
@click.option("--quiet", "-q", is_flag=True, help="No progress lines on stderr.")
def compare(scenario: Path, optimizers: str, seeds: str, particles: int | None, iterations: int | None,
            out_dir: Path, record_every: int, as_json: bool, quiet: bool) -> None:
    """Run several optimizers on SCENARIO over seeds; one .rrd shows them side by side."""
    from . import comparison
    from .sweep import parse_seeds

    names = comparison.parse_optimizers(optimizers)
    seed_list = parse_seeds(seeds)

    def progress(run: Any, done: int, total: int) -> None:
        if not quiet:
            r = run.result
            click.echo(f"compare: {run.optimizer} seed {run.seed}: gap {_number(r.gap_percent, 3)} %, "
                       f"{r.iterations} iterations, {r.seconds:.2f} s ({done}/{total})", err=True)

    outcome = comparison.compare_optimizers(scenario, names, seed_list, out_dir, progress=progress,
                                            overrides={"particles": particles, "iterations": iterations},
                                            record_every=record_every)
    if as_json:
        click.echo(json.dumps(outcome.to_dict()))
        return
    click.echo(comparison.table(outcome))


recording_file = click.Path(dir_okay=False, path_type=Path)


@main.command()
@click.argument("recording", type=recording_file)
@click.option("--json", "as_json", is_flag=True, help="Print the facts as one JSON object.")
def info(recording: Path, as_json: bool) -> None:
    """Summarize a .mcap or .rrd RECORDING: run, status, final gbest, streams, size."""
    from .formats.info import format_info, recording_info

    facts = recording_info(recording)
    click.echo(json.dumps(facts) if as_json else format_info(facts))


@main.command()
@click.argument("a", type=recording_file)
@click.argument("b", type=recording_file)
@click.option("--rtol", type=click.FloatRange(min=0), default=None, help="Relative tolerance [default: 1e-9].")
@click.option("--atol", type=click.FloatRange(min=0), default=None, help="Absolute tolerance [default: 1e-12].")
@click.option("--strict", is_flag=True, help="Also fail on differing metadata (scenario, seed, versions).")
@click.option("--json", "as_json", is_flag=True, help="Print the report as one JSON object.")
@click.option("--view", "view_out", type=click.Path(dir_okay=False, path_type=Path), metavar="OUT.rrd",
              help="Also write one Rerun recording of both runs (two .mcap): both curves, both swarms, the fork marked.")
@click.option("--fork-at", type=click.IntRange(min=0), metavar="N",
              help="With --view: the iteration to mark [default: the fork's recorded one, else the first divergence].")
def diff(a: Path, b: Path, rtol: float | None, atol: float | None, strict: bool, as_json: bool,
         view_out: Path | None, fork_at: int | None) -> None:
    """Compare two recordings; exit 0 if equal within tolerance, 1 if different, 2 on error."""
    from .formats import diff_recordings
    from .formats.compare import DEFAULT_ATOL, DEFAULT_RTOL

    if fork_at is not None and view_out is None:
        raise click.UsageError("--fork-at needs --view OUT.rrd")
    if view_out is not None and not (a.suffix.lower() == b.suffix.lower() == ".mcap"):
        raise InputError(f"--view: expected two .mcap recordings, got {a.name} and {b.name}")
    report = diff_recordings(a, b, rtol=DEFAULT_RTOL if rtol is None else rtol,
                             atol=DEFAULT_ATOL if atol is None else atol, strict=strict)
    if view_out is not None:
        from .comparison import compare_recordings

        compare_recordings(a, b, view_out, fork_at=fork_at, report=report)
        click.echo(f"psoviz: wrote {printable(str(view_out))}", err=True)
    click.echo(json.dumps(report.to_dict()) if as_json else report.text())
    sys.exit(0 if report.equal else 1)


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--size: expected WIDTHxHEIGHT like 1600x900, got {text!r}") from None
    if width < 64 or height < 64:
        raise InputError(f"--size: expected at least 64x64 pixels, got {text!r}")
    return width, height


@main.command()
@click.argument("recording", type=recording_file)
@click.option("--view", type=click.Choice(["2d", "3d", "metrics", "paths", "costs", "swarms", "all"]), default="all",
              show_default=True, help="Which figure: of a run the 2D map, the 3D cost landscape, the convergence "
              "plot; of a comparison (psoviz compare) the global-best paths, the cost curves, the swarms; or all.")
@click.option("--iteration", default="last", show_default=True, help="An iteration number, or 'last'.")
@click.option("--size", default="1600x900", show_default=True, help="Image size in pixels, WIDTHxHEIGHT.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), callback=_directory, default=Path("figures"),
              show_default=True, help="Directory for the PNG figures (and the GIF).")
@click.option("--gif", "gif_frames", type=click.IntRange(min=2), help="Also write an animation of N frames (2D).")
def render(recording: Path, view: str, iteration: str, size: str, out_dir: Path, gif_frames: int | None) -> None:
    """Render PNG figures of a .rrd RECORDING with the real Rerun viewer, headless."""
    from . import render as rendering
    from .formats import format_of

    if not format_of(recording).renders:
        raise InputError(
            f"{recording}: psoviz render draws .rrd recordings (the .mcap of the same run has no views): render the "
            f"run's .rrd, which psoviz run writes beside it, or record one again: psoviz run SCENARIO --seed N "
            f"--no-mcap (psoviz info {recording} names the scenario and seed; the run is the same)")
    if iteration == "last":
        at = None
    elif iteration.isascii() and iteration.isdigit():
        at = int(iteration)
    else:
        raise InputError(f"--iteration: expected a whole number or 'last', got {iteration!r}")
    views = None if view == "all" else (view,)  # all: the recording's own (a run's or a comparison's)
    for path in rendering.render(recording, out_dir, views=views, iteration=at, size=_size(size)):
        click.echo(printable(str(path)))
    if gif_frames:
        click.echo(printable(str(rendering.animate(recording, out_dir / f"{recording.stem}.gif", frames=gif_frames))))


@main.command()
@click.argument("recording", type=recording_file)
@click.option("--web", is_flag=True, help="Serve Rerun's web viewer on loopback and print its URL.")
@click.option("--port", type=click.IntRange(1024, 65535), default=9090, show_default=True, help="Web viewer port.")
@click.option("--grpc-port", type=click.IntRange(1024, 65535), default=9876, show_default=True,
              help="Port the web viewer fetches the recording from (forward it too, on a remote machine).")
def view(recording: Path, web: bool, port: int, grpc_port: int) -> None:
    """Open a .rrd or .mcap RECORDING in the Rerun viewer."""
    from urllib.parse import quote

    from .children import start_child, stop_child
    from .formats import format_of

    if not recording.exists():
        raise InputError(f"{recording}: no such file")
    # The viewer opens every format psoviz writes, and nothing else is offered it; a damaged
    # file is refused here: the viewer would show what it could read of it, and say nothing.
    format_of(recording).check(recording)
    from .rerun_binary import has_display, rerun_command

    if not web and not has_display():
        raise InputError(
            f"{recording}: no display to open the viewer on (neither DISPLAY nor WAYLAND_DISPLAY is set); "
            "use `psoviz view --web` and open the printed URL in a browser"
        )
    command = rerun_command() + [str(recording)]
    if web:
        if port == grpc_port:
            raise InputError(f"--port and --grpc-port must differ, both are {port}")
        command += ["--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", str(port), "--port", str(grpc_port)]
        # The page alone opens an empty viewer: the url parameter tells it where the recording is served.
        source = quote(f"rerun+http://127.0.0.1:{grpc_port}/proxy", safe="")
        url = f"http://127.0.0.1:{port}/?url={source}"
        click.echo(f"psoviz: serving the web viewer at {url} (Ctrl-C to stop; "
                   f"on a remote machine forward ports {port} and {grpc_port})", err=True)
        click.echo(url)  # alone on stdout, for scripts: URL=$(psoviz view run.rrd --web | head -1)
    viewer = start_child(command)
    try:
        code = viewer.wait()
    except KeyboardInterrupt:  # Ctrl-C, or SIGTERM (see psoviz.launch): the viewer goes with psoviz
        stop_child(viewer)
        raise
    sys.exit(code if code >= 0 else 128 - code)  # killed by signal N: the shell's 128 + N


@main.command()
@click.option("--out", "out_dir", type=click.Path(path_type=Path), callback=_directory, default=Path("docs/figures"),
              show_default=True, help="Directory for the figures and their README.md.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="The runs' seed.")
@click.option("--size", default="1200x800", show_default=True,
              help="3D and convergence figure size, WIDTHxHEIGHT; the 2D map keeps the world's aspect within it.")
@click.option("--no-gif", is_flag=True, help="Skip the animation of the swarm converging.")
@click.option("--scenarios", "scenarios_dir", type=click.Path(exists=True, file_okay=False, path_type=Path),
              help="Where the paper's scenario files are (default: the repository's scenarios/).")
def gallery(out_dir: Path, seed: int, size: str, no_gif: bool, scenarios_dir: Path | None) -> None:
    """Regenerate the figure gallery of the paper's four environments (2D, 3D, convergence, GIF)."""
    from .gallery import build_gallery

    build_gallery(out_dir, seed=seed, size=_size(size), scenarios_dir=scenarios_dir,
                  animation=None if no_gif else "three_obstacles", log=click.echo)
