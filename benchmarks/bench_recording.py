"""What recording costs: bare plan vs. Rerun, MCAP and both, side by side.

    python benchmarks/bench_recording.py            # 100 x 300 and 1000 x 1000 (about 3 minutes)
    python benchmarks/bench_recording.py --quick    # 100 x 300 only (about a minute)

The issue's target: recording BOTH files adds at most 50 % to the bare run time for
100 particles x 300 iterations (scenarios/three_obstacles.yaml, K = 8); 1000 particles x
1000 iterations records in under 60 s on a 2-core machine; memory stays bounded.

Prints figures and ratios; asserts nothing. Variants: ``bare`` (no recorder), ``rerun``
(.rrd only), ``mcap`` (.mcap only), ``both`` (what ``psoviz run`` writes); at 100 x 300 also
``both/every10`` (``--record-every 10``) and ``mcap/zstd`` (zstd chunks instead of lz4).
Columns: CPU and wall seconds and their ratio to bare, bytes per particle-iteration of each
file (particles x (iterations + 1)), total file size, process RSS before -> peak.

How it measures:

* The recorders are the ones ``psoviz run`` builds (:func:`psoviz.formats.build_recorders`):
  ``.rrd`` then ``.mcap``, each file written for real to a temporary directory; the timed
  region is the whole ``psoviz.plan`` call, so it includes opening, every write, the
  Rerun writer threads' flush and closing (renaming) both files.
* Each size runs in fresh child processes. A warm-up run first pays the one-off imports
  (rerun, pyarrow, mcap, protobuf, the Foxglove schemas) and first-use caches; those are
  printed on their own line and left out of the ratios.
* Times are CPU seconds of the whole process (every thread: Rerun encodes and writes in
  background threads, which wall time on 2 cores partly hides)
  and wall seconds, each the best of ``--repeats`` fresh processes that run every variant
  once, in rotated order. The machine is shared: CPU time is the figure to trust; wall time
  is shown because it is what a user waits.
* Peak memory is the process's RSS high-water mark during the run (``VmHWM``, reset before
  each run through ``/proc/self/clear_refs``), next to the RSS the process had before it
  (medians). 1000 x 1000 runs each variant in its own process, ``--large-repeats`` times.
* The optimum (visibility graph) is computed once and passed to every run: it is the same
  work with or without recorders, so leaving it out makes the ratio stricter, not looser.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("CI", "1")  # rerun 0.41: the only switch that keeps analytics off

SCENARIO = ROOT / "scenarios" / "three_obstacles.yaml"
VARIANTS = ("bare", "rerun", "mcap", "both")  # "both" is what `psoviz run` records
EXTRAS = ("both/every10", "mcap/zstd")  # 100 x 300 only: --record-every 10, MCAP with zstd chunks
TARGET_RATIO = 1.5
TARGET_LARGE_SECONDS = 60.0


def scenario(particles: int, iterations: int, waypoints: int = 8):
    import psoviz

    # patience past the limit: every run does all its iterations, so sizes and times compare
    return psoviz.load_scenario(SCENARIO).with_pso(
        particles=particles, iterations=iterations, waypoints=waypoints, patience=iterations + 1
    )


# --- memory ---------------------------------------------------------------------------


def _status_kb(field: str) -> int | None:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    return None


def _reset_peak() -> bool:
    """Reset the RSS high-water mark (Linux >= 4.0); False where that is not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _peak_mb(resettable: bool) -> float:
    kb = _status_kb("VmHWM") if resettable else None
    if kb is None:  # the process's lifetime peak
        kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb / 1024


# --- one run ---------------------------------------------------------------------------


def recorders(variant: str, directory: Path) -> list:
    """The observers of a variant, built the way `psoviz run` builds them."""
    from psoviz.formats import build_recorders

    kind, _, option = variant.partition("/")
    if kind == "bare":
        return []
    if option == "zstd":
        from psoviz.formats.mcap.recorder import McapRecorder

        return [McapRecorder(directory / f"{variant.replace('/', '-')}.mcap", compression="zstd")]
    every = int(option.removeprefix("every")) if option.startswith("every") else 1
    return build_recorders(directory, variant.replace("/", "-"), rrd=kind in ("rerun", "both"),
                           mcap=kind in ("mcap", "both"), record_every=every)


def run_once(variant: str, s, optimum, directory: Path) -> dict:
    """One timed plan() with the recorders of ``variant``; files stay in ``directory``."""
    import psoviz

    observers = recorders(variant, directory)
    gc.collect()
    rss_before = (_status_kb("VmRSS") or 0) / 1024
    resettable = _reset_peak()
    wall, cpu = time.perf_counter(), time.process_time()
    result = psoviz.plan(s, optimum=optimum, observers=observers)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    stem = directory / variant.replace("/", "-")
    files = {suffix: stem.with_suffix(f".{suffix}").stat().st_size
             for suffix in ("rrd", "mcap") if stem.with_suffix(f".{suffix}").exists()}
    return {
        "variant": variant, "wall": wall, "cpu": cpu, "files": files, "iterations": result.iterations,
        "rss_before_mb": rss_before, "peak_rss_mb": _peak_mb(resettable),
    }


def warm_up(directory: Path) -> dict:
    """Import the recorders' libraries and run each recorder once on a tiny scenario."""
    out = {}
    began = time.perf_counter()
    import rerun  # noqa: F401
    import pyarrow  # noqa: F401

    out["import rerun + pyarrow"] = time.perf_counter() - began
    began = time.perf_counter()
    from psoviz.formats.mcap.encode import Encoders

    Encoders.load()  # mcap, protobuf, foxglove schemas, descriptor pool
    out["import mcap + protobuf + foxglove schemas"] = time.perf_counter() - began
    import psoviz

    tiny = scenario(10, 5)
    optimum = psoviz.optimum_for(tiny)
    began = time.perf_counter()
    run_once("both", tiny, optimum, directory)
    out["first tiny recording (both), after the imports"] = time.perf_counter() - began
    return out


def child(particles: int, iterations: int, variants: list[str]) -> dict:
    import psoviz

    with tempfile.TemporaryDirectory(prefix="psoviz-bench-") as tmp:
        directory = Path(tmp)
        warm = warm_up(directory)
        s = scenario(particles, iterations)
        optimum = psoviz.optimum_for(s)
        runs = [run_once(v, s, optimum, directory) for v in variants]
    return {"warm_up": warm, "runs": runs, "particles": particles}


def spawn(particles: int, iterations: int, variants: list[str]) -> dict:
    args = [sys.executable, __file__, "--child", json.dumps([particles, iterations, variants])]
    done = subprocess.run(args, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"benchmark child failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def repeated(particles: int, iterations: int, variants: list[str], repeats: int) -> dict:
    """``repeats`` fresh processes, each running every variant once, in a rotated order.

    Fresh processes because rerun-sdk 0.41 keeps two threads of every closed RecordingStream
    alive, waking on the batcher's tick: dozens of runs in one process would tax the later ones.
    """
    runs, warm = [], {}
    for r in range(repeats):
        order = variants[r % len(variants):] + variants[: r % len(variants)]
        done = spawn(particles, iterations, order)
        runs += done["runs"]
        warm = warm or done["warm_up"]
    return {"runs": runs, "warm_up": warm}


# --- report ----------------------------------------------------------------------------


def summarize(runs: list[dict]) -> dict[str, dict]:
    out: dict[str, dict] = {}
    for variant in VARIANTS + EXTRAS:
        mine = [r for r in runs if r["variant"] == variant]
        if mine:
            out[variant] = {
                "cpu": min(r["cpu"] for r in mine), "wall": min(r["wall"] for r in mine),
                "files": mine[-1]["files"], "iterations": mine[-1]["iterations"], "n": len(mine),
                # medians: a run's peak can include what the run before it left to free
                "peak_rss_mb": statistics.median(r["peak_rss_mb"] for r in mine),
                "rss_before_mb": statistics.median(r["rss_before_mb"] for r in mine),
            }
    return out


def report(title: str, particles: int, results: dict[str, dict], warm: dict, large: bool) -> dict:
    print(title)
    for what, seconds in warm.items():
        print(f"  one-off (not in the ratios) {what}: {seconds:.3f} s wall")
    bare = results["bare"]
    print(f"  {'variant':13s} {'CPU s':>8s} {'x bare':>7s} {'wall s':>8s} {'x bare':>7s}"
          f" {'rrd B/pi':>9s} {'mcap B/pi':>10s} {'files MB':>9s} {'RSS MB':>14s}")
    for variant, r in results.items():
        cells = particles * (r["iterations"] + 1)  # particle-iterations, iteration 0 included
        rrd, mcap = r["files"].get("rrd"), r["files"].get("mcap")
        def per(size, cells=cells):
            return f"{size / cells:.0f}" if size else "-"

        total = sum(r["files"].values()) / 1e6
        print(f"  {variant:13s} {r['cpu']:8.3f} {r['cpu'] / bare['cpu']:7.2f} {r['wall']:8.3f}"
              f" {r['wall'] / bare['wall']:7.2f} {per(rrd):>9s} {per(mcap):>10s} {total:9.1f}"
              f" {r['rss_before_mb']:6.0f} -> {r['peak_rss_mb']:4.0f}")
    both = results["both"]
    if large:
        print(f"  target: both recorded in < {TARGET_LARGE_SECONDS:.0f} s: {both['wall']:.1f} s wall, "
              f"{both['cpu']:.1f} s CPU -> {'met' if both['wall'] < TARGET_LARGE_SECONDS else 'NOT met'}")
    else:
        cpu, wall = both["cpu"] / bare["cpu"], both["wall"] / bare["wall"]
        verdict = lambda ratio: "met" if ratio <= TARGET_RATIO else "NOT met"  # noqa: E731
        print(f"  target: both add <= {TARGET_RATIO - 1:.0%} (best of {both['n']}): +{cpu - 1:.0%} CPU "
              f"({verdict(cpu)}), +{wall - 1:.0%} wall ({verdict(wall)})")
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the 1000 x 1000 run")
    parser.add_argument("--repeats", type=int, default=7, help="processes (runs of each variant) at 100 x 300")
    parser.add_argument("--large-repeats", type=int, default=1, help="processes per variant at 1000 x 1000")
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(*json.loads(args.child))))
        return
    figures = {}
    small = repeated(100, 300, list(VARIANTS + EXTRAS), args.repeats)
    figures["100x300"] = report("100 particles x 300 iterations (K=8), three_obstacles", 100,
                                summarize(small["runs"]), small["warm_up"], large=False)
    if not args.quick:
        runs, warm = [], {}
        for _ in range(args.large_repeats):
            for variant in VARIANTS:  # one process each: the peak RSS is that variant's own
                done = spawn(1000, 1000, [variant])
                runs += done["runs"]
                warm = warm or done["warm_up"]
        title = f"1000 particles x 1000 iterations (K=8), best of {args.large_repeats} process(es) per variant"
        figures["1000x1000"] = report(title, 1000, summarize(runs), warm, large=True)
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()
