"""How much the Rerun recorder costs: time overhead, file size, memory.

    python benchmarks/bench_rerun_recording.py            # everything (about 2 minutes)
    python benchmarks/bench_rerun_recording.py --quick    # skip the 1000 x 1000 run

Prints figures and ratios; asserts nothing. Each case runs in a fresh child
process (so peak memory is its own). Times are the best of interleaved repeats,
both wall clock and CPU (this process, every thread: Rerun encodes and writes
in background threads, which wall time on 2 cores partly hides). The one-off
``import rerun`` is measured on its own line and left out of the ratios.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("CI", "1")  # rerun 0.41: the only switch that keeps analytics off

SCENARIO = ROOT / "scenarios" / "three_obstacles.yaml"


def scenario(particles: int, iterations: int, waypoints: int = 8):
    import psoviz

    # patience past the limit: every run does all its iterations, so sizes and times compare
    return psoviz.load_scenario(SCENARIO).with_pso(
        particles=particles, iterations=iterations, waypoints=waypoints, patience=iterations + 1
    )


def measure(function) -> tuple[float, float]:
    gc.collect()
    wall, cpu = time.perf_counter(), time.process_time()
    function()
    return time.perf_counter() - wall, time.process_time() - cpu


def child(particles: int, iterations: int, repeats: int, record_every: int, bare: bool) -> dict:
    """One case in this process: bare and recorded runs interleaved, best of ``repeats``."""
    import psoviz

    began = time.perf_counter()
    import rerun  # noqa: F401

    import_seconds = time.perf_counter() - began
    from psoviz.record.rerun_sink import RerunRecorder

    s = scenario(particles, iterations)
    optimum = psoviz.optimum_for(s)  # the same for both runs, not what is measured
    out: dict = {"import_rerun_s": import_seconds, "bare": [], "metrics": [], "recorded": []}
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "run.rrd"
        for _ in range(repeats):
            if bare:
                out["bare"].append(measure(lambda: psoviz.plan(s, optimum=optimum)))
                # what any recorder pays first: SwarmState.metrics, computed once per iteration
                just_metrics = [lambda state: state.metrics]
                out["metrics"].append(measure(lambda: psoviz.plan(s, optimum=optimum, observers=just_metrics)))
            recorder = RerunRecorder(path, record_every=record_every)
            out["recorded"].append(measure(lambda: psoviz.plan(s, optimum=optimum, observers=[recorder])))
        out["bytes"] = path.stat().st_size
        out["snapshots"] = recorder.iterations_recorded
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def run_case(particles: int, iterations: int, repeats: int, record_every: int = 1, bare: bool = True) -> dict:
    args = [sys.executable, __file__, "--child", json.dumps([particles, iterations, repeats, record_every, bare])]
    done = subprocess.run(args, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def report(title: str, particles: int, iterations: int, r: dict) -> None:
    best = lambda runs, i: min(run[i] for run in runs)  # noqa: E731
    print(title)
    print(f"  import rerun (once per process, not in the ratios): {r['import_rerun_s']:.3f} s")
    rec_wall, rec_cpu = best(r["recorded"], 0), best(r["recorded"], 1)
    if r["bare"]:
        bare_wall, bare_cpu = best(r["bare"], 0), best(r["bare"], 1)
        print(f"  bare run:      {bare_wall:7.3f} s wall  {bare_cpu:7.3f} s CPU")
        print(f"  recorded run:  {rec_wall:7.3f} s wall  {rec_cpu:7.3f} s CPU")
        metrics_cpu = best(r["metrics"], 1)
        print(f"  ratio recorded / bare: {rec_wall / bare_wall:.2f} wall, {rec_cpu / bare_cpu:.2f} CPU"
              f"  (target <= 1.5)")
        print(f"  recording adds {rec_cpu - bare_cpu:.3f} s CPU, of which {metrics_cpu - bare_cpu:.3f} s is"
              f" computing SwarmState.metrics (shared with the MCAP recorder)")
    else:
        print(f"  recorded run:  {rec_wall:7.3f} s wall  {rec_cpu:7.3f} s CPU  (target < 60 s)")
    cells = particles * r["snapshots"]
    print(f"  file: {r['bytes'] / 1e6:.1f} MB, {r['snapshots']} swarm snapshots, "
          f"{r['bytes'] / cells:.0f} bytes per particle-iteration")
    print(f"  peak RSS of the process: {r['peak_rss_mb']:.0f} MB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the 1000 x 1000 run")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(*json.loads(args.child))))
        return
    report("100 particles x 300 iterations (K=8)", 100, 300, run_case(100, 300, args.repeats))
    report("100 particles x 300 iterations, record_every=10", 100, 300, run_case(100, 300, args.repeats, 10))
    if not args.quick:
        report("1000 particles x 1000 iterations (K=8)", 1000, 1000, run_case(1000, 1000, 1, bare=True))


if __name__ == "__main__":
    main()
